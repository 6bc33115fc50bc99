"""The controllers: registered by name through the entry-point group `nsa.controllers`
(nsa.core.registry), or a controller outside any package by its import path.
No MuJoCo here: the laws are numpy and compiled per-point kernels (nsa.core.compiled)."""

from __future__ import annotations

from nsa.control.base import BaseController, Controller, InputLimits
from nsa.control.ikc import IKC
from nsa.control.jacobian_transpose import JacobianTranspose
from nsa.control.mpc import MPC, NSAMPC
from nsa.control.nsa import NSA
from nsa.control.passive import Passive
from nsa.control.qp import NSAQP
from nsa.control.unicycle_polar import Aicardi, Astolfi
from nsa.core.errors import ControllerError
from nsa.core.registry import Registry

REGISTRY = Registry(
    "nsa.controllers", BaseController, "nsa.control.BaseController", "controller", ControllerError
)


def controller_names() -> list[str]:
    """The registered controller types (entry-point group `nsa.controllers`, this package's
    own included), sorted, without importing them."""
    return REGISTRY.names()


def controller_class(kind: str) -> type[BaseController]:
    """The controller registered as `kind`, or the BaseController subclass at the import
    path `package.module:Class`; ControllerError, in one line, says why not."""
    return REGISTRY.load(kind)


__all__ = [
    "Aicardi",
    "Astolfi",
    "BaseController",
    "Controller",
    "IKC",
    "InputLimits",
    "JacobianTranspose",
    "MPC",
    "NSA",
    "NSAMPC",
    "NSAQP",
    "Passive",
    "controller_class",
    "controller_names",
]
