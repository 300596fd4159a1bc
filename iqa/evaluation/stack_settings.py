"""The in-process stack's mapping settings as a plain model: what the mapping core reads and the home's memory
the stack's live map starts from (its mode and decay). Building it reads no environment variable (DESIGN §7);
the mapping service keeps the memory in its own settings (MappingSettings), the in-process stack here."""

from __future__ import annotations

from pydantic import Field

from services.mapping.settings import MappingCoreSettings, MemorySettings


class LocalMappingSettings(MappingCoreSettings):
    """The mapping core's settings and the memory's (`LocalStack` reads its mode; the core reads neither)."""

    memory: MemorySettings = Field(default_factory=MemorySettings)
