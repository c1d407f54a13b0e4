"""Derivations through the cache: :func:`derive` is :func:`reducedmech.dynamics.derive`
with its result stored by the model's canonical content (:mod:`reducedmech.cache`)."""

from __future__ import annotations

import pickle

from . import cache
from .dynamics import DerivedMechanism
from .dynamics import derive as _derive
from .gcscope import fewer_collections

__all__ = ["derive"]


def _load(model):
    def load(payload: bytes) -> DerivedMechanism:
        derived = pickle.loads(payload)
        if not isinstance(derived, DerivedMechanism) or cache.model_content(derived.model) != content:
            raise ValueError("the entry holds another derivation")
        # The same content from another path: messages name this model's source.
        derived.model = derived.chain.model = model
        return derived

    content = cache.model_content(model)
    return content, load


def derive(model, *, reduce: bool = True) -> DerivedMechanism:
    """The derived mechanism of ``model`` (see :func:`reducedmech.dynamics.derive`), from
    the cache when an entry of the same content, package and code is there."""
    content, load = _load(model)
    key = cache.key("derive", content, reduce)
    return cache.memo("derive", key, lambda: _derive_collecting_less(model, reduce),
                      lambda d: pickle.dumps(d, protocol=pickle.HIGHEST_PROTOCOL), load)


def _derive_collecting_less(model, reduce):
    with fewer_collections():
        return _derive(model, reduce=reduce)
