"""Helpers shared by the tests: loopback endpoints, the stack under test, network namespaces, fixed episodes."""
