"""Every learner of the registry as a scikit-learn-style class, made from the registry's list at
import: ``lfo.learners.Transducer(memory=(2, 1)).fit(traces)``. A learner added to the Rust
registry appears here with no code to keep in sync.

Each class is a :class:`lfo.Learner` of one name: its keywords are ``memory``, ``encoding``,
``seed`` and the learner's own settings (docs/learners.md); ``fit`` returns a :class:`lfo.Model`
with ``predict_proba``, ``predict``, ``score``, ``sample_action``, ``save``; ``partial_fit`` adds
shards to the fitted model (pfa, transducer).
"""

from __future__ import annotations

from typing import Any

from . import _native
from ._native import Learner

__all__: list[str] = []


def _class_name(name: str) -> str:
    return "".join(part.capitalize() for part in name.split("_"))


def _make(name: str) -> type:
    def __new__(cls, memory: Any = None, encoding: str = "onehot", seed: int = 0, **params: Any) -> Learner:
        return Learner(name, memory=memory, encoding=encoding, seed=seed, **params)

    doc = (
        f"The registry's ``{name}`` learner: ``{_class_name(name)}(memory=3, encoding='onehot', "
        f"seed=0, **settings)`` is ``lfo.Learner('{name}', ...)``."
    )
    # A factory class: instances are `lfo.Learner`s, so `isinstance(x, lfo.Learner)` holds and
    # every method is the native one.
    return type(_class_name(name), (), {"__new__": __new__, "__doc__": doc, "name": name})


for _name in _native.names("learners"):
    _cls = _make(_name)
    globals()[_cls.__name__] = _cls
    __all__.append(_cls.__name__)
