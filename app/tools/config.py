"""Config objects for the cleaning tool, chosen by ``type:``.

```yaml
tool:
  type: serial            # or: sim
  port: /dev/ttyUSB0      # any pyserial URL works too (loop://, rfc2217://host:port)
  baudrate: 115200
  speed_rpm: 12000
```
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from app.config import Config


class _ToolCommon(Config):
    # Speed set before each enable (spindle rpm; a knife actuator ignores it).
    speed_rpm: float = Field(12000.0, ge=0)
    max_speed_rpm: float = Field(30000.0, gt=0)
    # enable() waits this long for the tool to report RUN near the set speed.
    spin_up_timeout_s: float = Field(2.0, gt=0)


class SerialToolConfig(_ToolCommon):
    """A tool controller on a serial line speaking the protocol in ``serial_tool.py``."""

    type: Literal["serial"] = "serial"
    port: str = Field(min_length=1)
    baudrate: int = Field(115200, gt=0)
    # Each command must be answered within this time (s).
    timeout_s: float = Field(0.5, gt=0, le=10)
    # Append and require the optional "*HH" XOR checksum (noisy lines near a spindle drive).
    checksum: bool = False


class SimToolConfig(_ToolCommon):
    """The simulated tool of the sim station."""

    type: Literal["sim"] = "sim"


ToolConfig = Annotated[SerialToolConfig | SimToolConfig, Field(discriminator="type")]
