"""Backend name -> trigger implementation, imported lazily."""

from __future__ import annotations

import importlib
from typing import Any

from drivers.errors import DriverInitError
from drivers.trigger.base import TriggerDevice
from drivers.trigger.config_trigger import TriggerConfig

BACKENDS: dict[str, tuple[str, str]] = {
    "can": ("drivers.trigger.can_bus", "CanTrigger"),
    "serial": ("drivers.trigger.serial_line", "SerialTrigger"),
}


def make_trigger(config: TriggerConfig, **kwargs: Any) -> TriggerDevice:
    """The (not yet connected) trigger device of ``config.backend``."""
    try:
        module_name, class_name = BACKENDS[config.backend]
    except KeyError:
        raise DriverInitError(
            f"unknown trigger backend {config.backend!r} (known: {', '.join(BACKENDS)})"
        ) from None
    device: TriggerDevice = getattr(importlib.import_module(module_name), class_name)(
        config, **kwargs
    )
    return device
