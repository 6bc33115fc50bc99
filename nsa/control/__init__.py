"""The controllers, by name; a controller outside the package by its import path.
No MuJoCo here: the laws are numpy and compiled per-point kernels (nsa.compiled)."""

from __future__ import annotations

import importlib

from nsa.control.base import BaseController, Controller, InputLimits
from nsa.control.ikc import IKC
from nsa.control.jacobian_transpose import JacobianTranspose
from nsa.control.mpc import MPC, NSAMPC
from nsa.control.nsa import NSA
from nsa.control.passive import Passive
from nsa.control.qp import NSAQP
from nsa.control.unicycle_polar import Aicardi, Astolfi
from nsa.errors import ControllerError

CONTROLLERS: dict[str, type[BaseController]] = {
    cls.name: cls
    for cls in (IKC, NSA, NSAQP, MPC, NSAMPC, Aicardi, Astolfi, JacobianTranspose, Passive)
}


def controller_class(kind: str) -> type[BaseController]:
    """The controller registered as `kind`, or the BaseController subclass at the import
    path `package.module:Class`; ControllerError (one line) says why not."""
    if ":" not in kind:
        if kind not in CONTROLLERS:
            raise ControllerError(
                f"unknown type {kind!r}; known: "
                f"{', '.join(CONTROLLERS)} (or a plug-in as "
                "package.module:Class)"
            )
        return CONTROLLERS[kind]
    module, _, attr = kind.partition(":")
    try:
        cls = getattr(importlib.import_module(module), attr)
    except Exception as err:  # ImportError, AttributeError, or whatever the module raises
        reason = " ".join(str(err).split())
        raise ControllerError(
            f"cannot load controller {kind!r}: {type(err).__name__}: {reason}"
        ) from None
    if not (isinstance(cls, type) and issubclass(cls, BaseController)):
        raise ControllerError(f"{kind!r} is not a subclass of nsa.control.BaseController")
    return cls


__all__ = [
    "Aicardi",
    "Astolfi",
    "BaseController",
    "Controller",
    "CONTROLLERS",
    "IKC",
    "InputLimits",
    "JacobianTranspose",
    "MPC",
    "NSA",
    "NSAMPC",
    "NSAQP",
    "Passive",
    "controller_class",
]
