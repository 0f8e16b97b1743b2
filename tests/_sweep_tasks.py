"""Top-level task functions for tests/test_sweep.py, importable by spawned worker processes.

(pytest puts tests/ on sys.path, and spawned workers inherit the parent's sys.path.)
"""

from __future__ import annotations

import os
import time
from typing import Any

import stickslip
from stickslip._device.bodies import RotaryDisk
from stickslip._device.friction import Coulomb
from stickslip._motor.motor import Device, Drive, motor_speed


def motor_speed_task(task: dict[str, Any]) -> dict[str, Any]:
    """A real stickslip computation: the disk's mean speed at one frequency and method."""
    point = motor_speed(
        Device(RotaryDisk.paper_like(), Coulomb()),
        stickslip.paper_model(),
        task["frequency_hz"],
        task["method"],
        Drive(cycles=6, steady_cycles=3),
    )
    return {"speed": point.speed}


def sleep_task(task: dict[str, Any]) -> dict[str, Any]:
    """Sleeps ``task["delay"]`` s; returns the worker's pid and the task's index."""
    time.sleep(task["delay"])
    return {"index": task["index"], "pid": os.getpid()}


def fail_at_task(task: dict[str, Any]) -> dict[str, Any]:
    """Raises for the task with ``fail`` set, else echoes ``x``."""
    if task.get("fail"):
        raise ValueError(f"bad x = {task['x']}\nsecond line")
    return {"x2": task["x"] * 2}


def nan_task(task: dict[str, Any]) -> dict[str, Any]:
    """Returns a NaN: not a result the journal may hold."""
    return {"value": float("nan"), "x": task["x"]}
