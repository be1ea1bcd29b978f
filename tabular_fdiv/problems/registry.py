"""The registry of problem factories: a name (or a gymnasium id, or a file) to the settings record that builds it.

A factory is a :class:`Factory` record: a name and a typed :class:`Settings`
class whose fields are the factory's options (type, default, docstring) and
whose ``build()`` makes the :class:`Problem`.  :data:`ENVIRONMENTS` holds the
named ones (``bandit``, ``gridworld``; ``ENVIRONMENTS.register(Factory(...))``
adds one, and every command that takes ``--env`` knows it); gymnasium's
toy-text ids are answered by a registered *resolver* (:func:`gymnasium_factory`),
asked only for names the registry does not hold; a JSON file is
:data:`FILE_FACTORY` (``--mdp``).
"""


from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import FdivError
from ..registry import Registry, check_options
from .bandit import BanditSettings
from .files import FileSettings
from .gridworld import GridworldSettings
from .record import Problem, Settings

__all__ = ["Factory", "ENVIRONMENTS", "FILE_FACTORY", "gymnasium_factory", "factories", "make_problem"]


@dataclass(frozen=True)
class Factory:
    """A problem factory: its name and the settings record that builds its problems.

    Attributes:
        name: the ``--env`` name (registered names are lower case).
        settings: the :class:`Settings` subclass; its fields are the options.
        description: one line for the docs.
        name_option: the settings field that receives the name looked up
            (gymnasium: ``env`` gets the id); ``None``: the name is not an option.
        prepare: ``prepare(options) -> options`` applied before the settings are
            made (gymnasium: ``key=value`` strings parsed into typed pairs).
    """

    name: str
    settings: type[Settings]
    description: str = ""
    name_option: str | None = None
    prepare: Callable[[dict[str, Any]], dict[str, Any]] | None = None

    def options(self) -> tuple[str, ...]:
        """The options a user may pass (the settings' fields, less the one the name fills)."""
        return tuple(o for o in self.settings.option_names() if o != self.name_option)

    def make(self, name: str | None = None, **options: Any) -> Problem:
        """Check the options, build the settings (``None`` values dropped: the defaults apply) and the problem."""
        given = {k: v for k, v in options.items() if v is not None}
        check_options(f"{self.settings.kind} problems", given, self.options())
        if self.name_option is not None:
            given[self.name_option] = self.name if name is None else name
        if self.prepare is not None:
            given = self.prepare(given)
        return self.settings(**given).build()


#: The named environment factories (gymnasium ids are answered by :func:`gymnasium_factory`).
ENVIRONMENTS: Registry[Factory] = Registry("env", "environment", (
    Factory("bandit", BanditSettings, "the paper's three-armed bandit with a fixed expert (section 5.1)"),
    Factory("gridworld", GridworldSettings, "the paper's 3x3 gridworld with a noisy expert (section 5.1)"),
))

#: The factory behind ``--mdp FILE``: a JSON problem (``path`` is the file).
FILE_FACTORY = Factory("file", FileSettings, "a JSON MDP or problem file (fdiv export writes one)", "path")


def _parse_env_args(options: dict[str, Any]) -> dict[str, Any]:
    from .toytext import parse_env_args

    args = options.get("env_args")
    if isinstance(args, (list, tuple)) and all(isinstance(a, str) for a in args):
        options = {**options, "env_args": parse_env_args(args)}
    return options


def gymnasium_factory(name: str) -> Factory:
    """The resolver of gymnasium ids: every name the registry does not hold is tried as one.

    The id itself is checked when the settings are made (an unknown id is the
    error ``env: unknown environment ...``); gymnasium is imported only then.
    """
    from .toytext import GymSettings

    return Factory(name, GymSettings, "a gymnasium toy-text environment", "env", _parse_env_args)


ENVIRONMENTS.add_resolver(gymnasium_factory, "gymnasium toy-text ids such as FrozenLake-v1")


def factories() -> tuple[Factory, ...]:
    """Every kind of factory: the registered ones, gymnasium's and the file's (for option blocks and docs)."""
    return (*ENVIRONMENTS.values(), gymnasium_factory("FrozenLake-v1"), FILE_FACTORY)


def make_problem(env: str | None = None, *, mdp: str | Path | None = None, **options: Any) -> Problem:
    """Build a problem by name: a registered factory, a gymnasium toy-text id, or a JSON file.

    Args:
        env: an environment name or a gymnasium id (exclusive with ``mdp``).
        mdp: a JSON MDP file (exclusive with ``env``).
        options: the factory's settings (``None`` values are dropped: the
            factory's defaults apply); an option the factory does not take is
            refused, naming it.
    """
    if (env is None) == (mdp is None):
        raise FdivError("env: give exactly one of --env NAME and --mdp FILE")
    if mdp is not None:
        return FILE_FACTORY.make(str(mdp), **options)
    key = str(env).strip()
    return ENVIRONMENTS.lookup(key).make(key, **options)
