"""The registry of problem factories: a name (or a gymnasium id, or a file) to its settings record."""


from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import FdivError
from .bandit import BanditSettings
from .files import FileSettings
from .gridworld import GridworldSettings
from .record import Problem, Settings

#: The named environment factories (gymnasium ids are the others).
ENVIRONMENTS: dict[str, type[Settings]] = {"bandit": BanditSettings, "gridworld": GridworldSettings}


def make_problem(env: str | None = None, *, mdp: str | Path | None = None, **options: Any) -> Problem:
    """Build a problem by name: ``bandit``, ``gridworld``, a gymnasium toy-text id, or a JSON file.

    Args:
        env: an environment name or a gymnasium id (exclusive with ``mdp``).
        mdp: a JSON MDP file (exclusive with ``env``).
        options: the factory's settings (``None`` values are dropped: the
            factory's defaults apply); an option the factory does not take is
            refused, naming it.
    """
    given = {k: v for k, v in options.items() if v is not None}
    if (env is None) == (mdp is None):
        raise FdivError("env: give exactly one of --env NAME and --mdp FILE")
    if mdp is not None:
        cls: type[Settings] = FileSettings
        given["path"] = str(mdp)
    else:
        key = str(env).strip()
        if key.lower() in ENVIRONMENTS:
            cls = ENVIRONMENTS[key.lower()]
        else:
            from .toytext import GymSettings, parse_env_args

            cls = GymSettings
            given["env"] = key
            args = given.get("env_args")
            if isinstance(args, (list, tuple)) and all(isinstance(a, str) for a in args):
                given["env_args"] = parse_env_args(args)
    allowed = cls.option_names()
    for k in given:
        if k not in allowed:
            shown = [o for o in allowed if o not in ("path", "env")]
            raise FdivError(f"{k}: does not apply to {cls.kind} problems (their options: {', '.join(shown)})")
    return cls(**given).build()
