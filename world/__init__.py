"""The home and robot model every process shares: scenes, kitchens, arrangements, robot, vocabulary, cameras."""
