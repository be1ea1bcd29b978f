"""JSON MDP files: reading (dense and sparse transitions, expert, class, modes, layout, family) and writing."""


from __future__ import annotations

import itertools
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

from .. import inputs
from ..errors import FdivError
from ..noise import NOISE_MODELS, get_noise
from ..resources import PY_FLOAT, require
from .record import (MAX_HORIZON, ClassSpec, GridLayout, Modes, Problem, Settings, check_eps, check_json_int,
                     deterministic_class, json_repr, option)

if TYPE_CHECKING:  # numpy, scipy and the core load when a file is read (fdiv --help reads the options only)
    import numpy as np
    import scipy.sparse as sp

    from ..mdp import FiniteMDP
    from ..policy import PolicySet, ProductClass

_REQUIRED = ("horizon", "initial", "transitions", "policies")
_OPTIONAL = ("states", "actions", "name", "expert", "class", "modes", "mode_scope", "layout", "family")
#: Deepest nesting a JSON MDP document may have (transitions are 3 deep inside the top object).
MAX_JSON_DEPTH = 8


def _depth_ok(text: str) -> bool:
    """Whether brackets never nest deeper than :data:`MAX_JSON_DEPTH` (outside strings).

    Vectorised over the characters when the text has no backslash (then every quote opens or closes a
    string); the character loop otherwise.
    """
    import numpy as np

    if "\\" not in text:
        b = np.frombuffer(text.encode("utf-8", "surrogatepass"), dtype=np.uint8)
        marks = b[(b == ord('"')) | (b == ord("[")) | (b == ord("{")) | (b == ord("]")) | (b == ord("}"))]
        quote = marks == ord('"')
        outside = (np.cumsum(quote) % 2 == 0) & ~quote
        step = np.where(outside & ((marks == ord("[")) | (marks == ord("{"))), 1,
                        np.where(outside & ((marks == ord("]")) | (marks == ord("}"))), -1, 0))
        return marks.size == 0 or int(np.cumsum(step).max(initial=0)) <= MAX_JSON_DEPTH
    depth, in_str, esc = 0, False, False
    for ch in text:
        if in_str:
            if esc:
                esc = False
            elif ch == "\\":
                esc = True
            elif ch == '"':
                in_str = False
        elif ch == '"':
            in_str = True
        elif ch in "[{":
            depth += 1
            if depth > MAX_JSON_DEPTH:
                return False
        elif ch in "]}":
            depth -= 1
    return True


def _read_json(source: str | Path) -> Any:
    path = Path(source)
    where = str(path)
    raw = inputs.read_input("mdp", path)  # a regular file: a FIFO, a folder or a device is refused unopened
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise FdivError(f"mdp: {where} is not UTF-8 text (byte {e.start})") from None
    if not _depth_ok(text):
        raise FdivError(f"mdp: {where} nests deeper than {MAX_JSON_DEPTH} levels")
    try:
        return inputs.json_text(text, f"mdp: {where}", parse_constant=lambda c: float(c))  # keys unique
    except json.JSONDecodeError as e:
        raise FdivError(f"mdp: malformed JSON in {where} at line {e.lineno} column {e.colno}: {e.msg}") from None
    except FdivError:  # a key given twice: its own message
        raise
    except (RecursionError, ValueError) as e:
        raise FdivError(f"mdp: unreadable JSON in {where}: {e}") from None


def _numbers(x: Any, field_name: str, depth: int) -> Any:
    """Nested lists of JSON numbers exactly ``depth`` deep (no strings, booleans or nulls)."""
    if depth == 0:
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise FdivError(f"{field_name}: must be a number (got {json_repr(x)})")
        if isinstance(x, int) and abs(x) > inputs.FLOAT_MAX_INT:
            raise FdivError(f"{field_name}: must be a number within float range (got {json_repr(x)})")
        return x
    if not isinstance(x, list):
        raise FdivError(f"{field_name}: must be a (non-ragged) array of numbers (got {type(x).__name__})")
    return [_numbers(v, field_name, depth - 1) for v in x]


def _label_list(x: Any, field_name: str) -> tuple[str, ...]:
    """A file's label list: strings, at least one (an empty list names nothing; leave the key out for the
    default labels ``"0"``, ``"1"``, ...); :class:`FiniteMDP` checks the count and that they are distinct."""
    if not isinstance(x, list) or not all(isinstance(v, str) for v in x):
        raise FdivError(f"{field_name}: must be a list of strings (got {json_repr(x)})")
    if not x:
        raise inputs.fail(field_name, "must list one label per entry, not none (leave the key out for the default "
                                      "labels)", x)
    return tuple(x)


def load_mdp_json(source: str | Path | Mapping[str, Any]) -> tuple[FiniteMDP, dict[str, np.ndarray]]:
    """Read the JSON MDP format: the MDP and its named policies.

    ``{"horizon": int, "initial": [S], "transitions": [S][A][S],
    "policies": {"name": [S][A], ...}}`` with optional ``"states"``,
    (``transitions`` also in the sparse form ``{"shape": [S, A, S], "entries":
    [[s, a, s_next, p], ...]}``: duplicates summed, every ``(s, a)`` row present),
    ``"actions"`` (label lists) and ``"name"``, and the problem keys that
    :func:`load_problem` reads (``expert``, ``class``, ``modes``,
    ``mode_scope``, ``layout``, ``family``).  Probabilities are JSON numbers
    (not strings or booleans), labels strings, the horizon an integer in
    ``[1, MAX_HORIZON]``.

    Args:
        source: a path, or an already parsed mapping.

    Raises:
        FdivError: unreadable or non-UTF-8 file, malformed or too deeply nested
            JSON, missing or unknown keys, or any invalid field; the message
            names the field and value.
    """
    mdp, policies, _ = _load_doc(source)
    return mdp, policies


def _load_doc(source: str | Path | Mapping[str, Any]) -> tuple[FiniteMDP, dict[str, np.ndarray], Mapping[str, Any]]:
    from ..mdp import FiniteMDP, check_distribution

    if isinstance(source, Mapping):
        doc: Any = source
        where = "mdp"
    else:
        where = str(source)
        doc = _read_json(source)
    if not isinstance(doc, Mapping):
        raise FdivError(f"mdp: the top level of {where} must be an object (got {json_repr(doc, 40)})")
    missing = [k for k in _REQUIRED if k not in doc]
    if missing:
        raise FdivError(f"mdp: missing key {missing[0]!r} in {where}")
    unknown = [k for k in doc if k not in _REQUIRED + _OPTIONAL]
    if unknown:
        raise FdivError(f"mdp: unknown key {unknown[0]!r} in {where} "
                        f"(allowed: {', '.join(_REQUIRED + _OPTIONAL)})")
    horizon = doc["horizon"]
    if isinstance(horizon, bool) or not isinstance(horizon, int):
        raise FdivError(f"horizon: must be an integer >= 1 (got {json_repr(horizon)})")
    check_json_int("horizon", horizon, 1, MAX_HORIZON)
    if "name" in doc and not isinstance(doc["name"], str):
        raise FdivError(f"name: must be a string (got {json_repr(doc['name'])})")
    states = _label_list(doc["states"], "states") if "states" in doc else ()
    actions = _label_list(doc["actions"], "actions") if "actions" in doc else ()
    trans = doc["transitions"]
    P = _sparse_json(trans) if isinstance(trans, Mapping) else _numbers(trans, "transitions", 3)
    mdp = FiniteMDP(P, _numbers(doc["initial"], "initial", 1), horizon,
                    states=states, actions=actions, name=doc.get("name", "mdp"))
    pols = doc["policies"]
    if not isinstance(pols, Mapping) or not pols:
        raise FdivError("policies: must be a non-empty object mapping names to [S][A] arrays")
    policies = {}
    for name, pi in pols.items():
        policies[str(name)] = check_distribution(_numbers(pi, f"policies.{name}", 2), f"policies.{name}",
                                                 shape=(mdp.n_states, mdp.n_actions))
    return mdp, policies, doc


#: Entries a sparse ``transitions`` object may list (each costs about 200 bytes parsed).
MAX_SPARSE_ENTRIES = 50_000_000
#: The largest state count, action count and ``S * A`` a sparse shape may give (row indices ``s * A + a``
#: and next-state indices stay far inside int64).
MAX_SPARSE_SIZE = 2**40


def _sparse_json(x: Mapping[str, Any]) -> sp.csr_array:
    """The sparse JSON form ``{"shape": [S, A, S], "entries": [[s, a, s_next, p], ...]}`` as CSR ``(S·A, S)``.

    Duplicate ``(s, a, s_next)`` entries are summed; every ``(s, a)`` row must be
    present (and sum to one, as in the dense form: :class:`FiniteMDP` checks).
    """
    import numpy as np
    import scipy.sparse as sp

    keys = sorted(x)
    if keys != ["entries", "shape"]:
        raise FdivError(f"transitions: a sparse form has exactly the keys 'shape' and 'entries' "
                        f"(got {json_repr(keys)})")
    shape = x["shape"]
    if not isinstance(shape, list) or len(shape) != 3:
        raise FdivError(f"transitions.shape: must be [S, A, S] with positive integers (got {json_repr(shape)})")
    # each size an integer in [1, MAX_SPARSE_SIZE], checked on the Python int before numpy sees it
    S, A, S2 = (inputs.integer("transitions.shape", v, 1, MAX_SPARSE_SIZE) for v in shape)
    if S * A > MAX_SPARSE_SIZE:
        raise inputs.fail("transitions.shape", f"has S x A = {S * A} (s, a) rows, over the limit {MAX_SPARSE_SIZE}",
                          shape)
    if S2 != S:
        raise FdivError(f"transitions.shape: the next-state size must equal the state count (got {json_repr(shape)})")
    entries = x["entries"]
    if not isinstance(entries, list) or not entries:
        raise FdivError(f"transitions.entries: must be a non-empty list of [s, a, s_next, p] "
                        f"(got {json_repr(entries)})")
    if len(entries) > MAX_SPARSE_ENTRIES:
        raise FdivError(f"transitions.entries: {len(entries)} entries exceed the limit {MAX_SPARSE_ENTRIES}")
    require("transitions", 64.0 * len(entries), f"{len(entries)} sparse transition entries")
    arr = _entries_fast(entries, (S, A, S))
    if arr is None:  # something is wrong: find the first bad entry, entry by entry, for the message
        _first_bad_entry(entries, (S, A, S))
        arr = np.array(entries, dtype=float)
    idx = arr[:, :3].astype(np.int64)
    rows = idx[:, 0] * A + idx[:, 1]
    _every_row_present(rows, S, A, len(entries))  # before any array of size S * A
    return sp.csr_array((arr[:, 3], (rows, idx[:, 2])), shape=(S * A, S))


def _first_bad_entry(entries: list, limits: tuple[int, int, int]) -> None:
    """Raise for the first entry that is not ``[s, a, s_next, p]`` within ``limits`` with ``p >= 0`` finite."""
    for k, e in enumerate(entries):
        if not isinstance(e, list) or len(e) != 4:
            raise FdivError(f"transitions.entries[{k}]: must be [s, a, s_next, p] (got {json_repr(e)})")
        for j in range(3):
            v = e[j]
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < limits[j]:
                name = ("s", "a", "s_next")[j]
                raise FdivError(f"transitions.entries[{k}]: {name} must be an integer in [0, {limits[j] - 1}], "
                                f"got {json_repr(v)}")
        inputs.number(f"transitions.entries[{k}].p", e[3], lo=0.0)


def _every_row_present(rows: np.ndarray, S: int, A: int, n: int) -> None:
    """Raise, naming the first ``(s, a)`` row without an entry, unless every one of the ``S * A`` rows has one.

    Works on the entries' row indices alone (sorted unique, O(entries)), so a huge ``shape`` with few
    entries is refused without any array of size ``S * A``.
    """
    import numpy as np

    present = np.unique(rows)
    if present.size == S * A:
        return
    gaps = np.flatnonzero(present != np.arange(present.size))
    s, a = divmod(int(gaps[0]) if gaps.size else int(present.size), A)
    raise FdivError(f"transitions[{s}, {a}]: must sum to 1 (got 0: the row has no entry; transitions.shape has "
                    f"{S} x {A} = {S * A} (s, a) rows and the file stores {n} entries)")


def _entries_fast(entries: list, limits: tuple[int, int, int]) -> np.ndarray | None:
    """``entries`` as an (n, 4) float array when every entry is valid (checked without a Python loop per
    entry); ``None`` when any is not (the caller then finds it, entry by entry)."""
    import numpy as np

    if set(map(type, entries)) != {list} or set(map(len, entries)) != {4}:
        return None
    cols = list(zip(*entries))
    if any(set(map(type, cols[j])) != {int} for j in range(3)) or not set(map(type, cols[3])) <= {int, float}:
        return None
    try:
        arr = np.fromiter(itertools.chain.from_iterable(entries), dtype=float, count=4 * len(entries)).reshape(-1, 4)
    except OverflowError:  # an integer beyond float range: the entry-by-entry check names it
        return None
    idx, p = arr[:, :3], arr[:, 3]
    if np.any(idx < 0) or np.any(idx >= np.array(limits)) or not np.all(np.isfinite(p)) or np.any(p < 0):
        return None
    return arr


def _transitions_json(mdp: FiniteMDP) -> Any:
    """Dense ``[S][A][S]`` for a dense MDP; the sparse form (entries sorted by s, a, s_next) for a sparse one."""
    if not mdp.sparse:
        return mdp.P.tolist()
    s, a, t, p = mdp.edges()
    return {"shape": [mdp.n_states, mdp.n_actions, mdp.n_states],
            "entries": [[int(i), int(j), int(k), float(v)] for i, j, k, v in zip(s, a, t, p)]}


def mdp_to_json(mdp: FiniteMDP, policies: Mapping[str, np.ndarray]) -> dict[str, Any]:
    """The JSON MDP document for ``mdp`` and named policies (inverse of :func:`load_mdp_json`).

    Transitions are written in the form the MDP stores them: dense ``[S][A][S]``
    or the sparse ``{"shape", "entries"}`` form.
    """
    import numpy as np

    return {
        "name": mdp.name,
        "horizon": mdp.horizon,
        "states": list(mdp.states),
        "actions": list(mdp.actions),
        "initial": mdp.rho0.tolist(),
        "transitions": _transitions_json(mdp),
        "policies": {k: np.asarray(v, dtype=float).tolist() for k, v in policies.items()},
    }


def _state_index(mdp: FiniteMDP, x: Any, field_name: str) -> int:
    """A state given as an index or a label."""
    if isinstance(x, str) and x in mdp.states:
        return mdp.states.index(x)
    if isinstance(x, bool) or not isinstance(x, int) or not 0 <= x < mdp.n_states:
        raise FdivError(f"{field_name}: must be a state index in [0, {mdp.n_states - 1}] or a state label "
                        f"(got {json_repr(x)})")
    return x


def _pairs_mask(mdp: FiniteMDP, pairs: Any, field_name: str) -> np.ndarray:
    """``mask[s, a]`` from a list of ``[s, a]`` pairs (indices or labels)."""
    import numpy as np

    if not isinstance(pairs, list) or not pairs:
        raise FdivError(f"{field_name}: must be a non-empty list of [state, action] pairs (got {json_repr(pairs)})")
    mask = np.zeros((mdp.n_states, mdp.n_actions), dtype=bool)
    for pair in pairs:
        if not isinstance(pair, list) or len(pair) != 2:
            raise FdivError(f"{field_name}: each entry must be a [state, action] pair (got {json_repr(pair)})")
        s = _state_index(mdp, pair[0], field_name)
        a = pair[1]
        if isinstance(a, str) and a in mdp.actions:
            a = mdp.actions.index(a)
        if isinstance(a, bool) or not isinstance(a, int) or not 0 <= a < mdp.n_actions:
            raise FdivError(f"{field_name}: action {pair[1]!r} lies outside the MDP's {mdp.n_actions} actions"[:200])
        mask[s, a] = True
    return mask


def _object(doc: Mapping[str, Any], key: str, allowed: tuple[str, ...]) -> Mapping[str, Any]:
    x = doc[key]
    if not isinstance(x, Mapping):
        raise FdivError(f"{key}: must be an object (got {json_repr(x)})")
    for k in x:
        if k not in allowed:
            raise FdivError(f"{key}: unknown key {k!r} (allowed: {', '.join(allowed)})")
    return x


@dataclass(frozen=True)
class FileSettings(Settings):
    """A problem from a JSON MDP file (:func:`load_problem`).

    Attributes:
        path: the file.
        noise, eps: override the file's ``class`` noise model and level.
    """

    kind: ClassVar[str] = "file"
    path: str = ""
    noise: str | None = option(None, help="Control-noise model (files: overrides the file's).",
                               choices=lambda: tuple(NOISE_MODELS))
    eps: float | None = option(None, type=float, help="Control noise (files: overrides the file's).")

    def __post_init__(self) -> None:
        if not isinstance(self.path, (str, Path)) or not str(self.path):
            raise FdivError(f"mdp: must name a JSON file (got {self.path!r})")
        object.__setattr__(self, "path", str(self.path))
        if self.noise is not None:
            object.__setattr__(self, "noise", get_noise(self.noise).name)
        if self.eps is not None:
            object.__setattr__(self, "eps", check_eps("eps", self.eps))

    def build(self) -> Problem:
        """The file's MDP, expert, class, modes, layout and family."""
        return load_problem(self.path, noise=self.noise, eps=self.eps, settings=self)


def load_problem(source: str | Path | Mapping[str, Any], *, noise: str | None = None, eps: float | None = None,
                 settings: Settings | None = None) -> Problem:
    """A whole :class:`Problem` from the JSON MDP format.

    Beyond :func:`load_mdp_json`'s keys:

    * ``"expert"``: the name of the expert's policy (default ``"expert"``);
    * ``"class"``: ``{"kind": "deterministic", "noise": M, "eps": E, "fixed":
      [s, ...]}`` (one action per state executed under control noise; the
      default, with noise ``uniform`` and ``eps`` 0; ``fixed`` states keep the
      expert's distribution as their only option) or ``{"kind": "listed"}``
      (the file's policies other than the expert; over a single state this is
      a product class, as the bandit's {A, B, M}).  ``noise`` / ``eps`` here
      override the file's.  Policies in a file are executed distributions; the
      class's noise applies to the class's own choices only;
    * ``"modes"``: ``{"name": [[s, a], ...], ...}`` (indices or labels) and
      optionally ``"mode_scope"``: ``[[s, a], ...]`` (default: every action at
      the states the modes mention); see :class:`~tabular_fdiv.problems.record.Modes`;
    * ``"layout"``: ``{"rows", "cols", "start", "marks": [[s, letter], ...],
      "centre"}`` for arrow displays;
    * ``"family"``: ``{"kind": "softmax"}`` (the default) or ``{"kind":
      "cosine_softmax", "offsets": [S][A], "free": [s, ...], "sharpness": k,
      "noise": M, "eps": E}`` (see :mod:`tabular_fdiv.parametric`).
    """
    mdp, policies, doc = _load_doc(source)
    if settings is None:
        settings = FileSettings(str(source) if not isinstance(source, Mapping) else "-")
    expert_name = _expert_name(doc, policies)
    expert = policies[expert_name]
    spec_doc = _object(doc, "class", ("kind", "noise", "eps", "fixed")) if "class" in doc else {}
    spec = _class_spec(spec_doc, noise, eps)
    layout = _layout(doc, mdp) if "layout" in doc else None
    if spec.kind == "listed":
        policy_class: ProductClass | PolicySet = _listed_class(mdp, spec_doc, policies, expert_name)
    else:
        policy_class = _deterministic_class(mdp, spec, spec_doc, expert, layout)
    modes = _modes(doc, mdp)
    family_factory, family_options = _family(doc, mdp, spec, expert), ()
    return Problem(mdp, expert, policy_class, settings, spec, family_factory=family_factory,
                   family_options=family_options, modes=modes, layout=layout, named_policies=policies)


def _expert_name(doc: Mapping[str, Any], policies: Mapping[str, np.ndarray]) -> str:
    """The file's ``"expert"``: the name of one of its policies (default ``"expert"``)."""
    expert_name = doc.get("expert", "expert")
    if not isinstance(expert_name, str):
        raise FdivError(f"expert: must name a policy of the file (got {json_repr(expert_name)})")
    if expert_name not in policies:
        raise FdivError(f"expert: unknown policy {expert_name!r} (in the file: {', '.join(list(policies)[:20])})")
    return expert_name


def _class_spec(spec_doc: Mapping[str, Any], noise: str | None, eps: float | None) -> ClassSpec:
    """The file's ``"class"`` kind, noise and level, with ``noise`` / ``eps`` overriding the file's."""
    kind = spec_doc.get("kind", "deterministic")
    if not isinstance(kind, str):
        raise FdivError(f"class.kind: must be a string (got {json_repr(kind)})")
    file_noise = spec_doc.get("noise", "uniform")
    if not isinstance(file_noise, str):
        raise FdivError(f"class.noise: must be a string (got {json_repr(file_noise)})")
    file_eps = inputs.probability("class.eps", spec_doc.get("eps", 0.0))
    return ClassSpec(kind, noise if noise is not None else file_noise, eps if eps is not None else file_eps)


def _layout(doc: Mapping[str, Any], mdp: FiniteMDP) -> GridLayout:
    """The file's ``"layout"``: rows, cols, start, marks and centre, states by index or label."""
    ld = _object(doc, "layout", ("rows", "cols", "start", "marks", "centre"))
    for k in ("rows", "cols"):
        if k not in ld:
            raise FdivError(f"layout.{k}: missing")
    rows = check_json_int("layout.rows", ld["rows"], 1)
    cols = check_json_int("layout.cols", ld["cols"], 1)
    if rows * cols > mdp.n_states:
        raise FdivError(f"layout: {rows}x{cols} cells exceed the MDP's {mdp.n_states} states")
    marks = {}
    if not isinstance(ld.get("marks", []), list):
        raise FdivError(f"layout.marks: must be a list of [state, letter] pairs (got {json_repr(ld['marks'])})")
    for m in ld.get("marks", []):
        if not isinstance(m, list) or len(m) != 2 or not isinstance(m[1], str):
            raise FdivError(f"layout.marks: each entry must be [state, letter] (got {json_repr(m)})")
        marks[_state_index(mdp, m[0], "layout.marks")] = m[1]
    start = None if ld.get("start") is None else _state_index(mdp, ld["start"], "layout.start")
    centre = None if ld.get("centre") is None else _state_index(mdp, ld["centre"], "layout.centre")
    return GridLayout(rows, cols, start=start, marks=marks, centre=centre)


def _listed_class(mdp: FiniteMDP, spec_doc: Mapping[str, Any], policies: Mapping[str, np.ndarray],
                  expert_name: str) -> ProductClass | PolicySet:
    """A ``listed`` class: the file's policies other than the expert (a product class over one state)."""
    import numpy as np

    from ..policy import PolicySet, ProductClass

    names = tuple(k for k in policies if k != expert_name)
    if not names:
        raise FdivError("class: a listed class needs policies other than the expert in the file")
    if "fixed" in spec_doc:
        raise FdivError("class.fixed: applies to a deterministic class only")
    stacked = np.stack([policies[k] for k in names])
    # over one state a list is a product class (one option per state): searchable like the others
    return (ProductClass((stacked[:, 0],), (names,)) if mdp.n_states == 1
            else PolicySet(stacked, names))


def _deterministic_class(mdp: FiniteMDP, spec: ClassSpec, spec_doc: Mapping[str, Any], expert: np.ndarray,
                         layout: GridLayout | None) -> ProductClass:
    """A ``deterministic`` class whose ``fixed`` states keep the expert's distribution as their one option."""
    fixed_list = spec_doc.get("fixed", [])
    if not isinstance(fixed_list, list):
        raise FdivError(f"class.fixed: must be a list of states (got {json_repr(fixed_list)})")
    fixed = {}
    for s in fixed_list:
        i = _state_index(mdp, s, "class.fixed")
        fixed[i] = (expert[i], layout.marks.get(i, "*") if layout else "*")
    return deterministic_class(mdp, spec, fixed=fixed, layout=layout)


def _modes(doc: Mapping[str, Any], mdp: FiniteMDP) -> Modes | None:
    """The file's ``"modes"`` and ``"mode_scope"`` (``None`` without modes)."""
    import numpy as np

    if "modes" in doc:
        md = doc["modes"]
        if not isinstance(md, Mapping) or not md:
            raise FdivError(f"modes: must be a non-empty object mapping names to [state, action] pairs "
                            f"(got {json_repr(md)})")
        masks = np.stack([_pairs_mask(mdp, v, f"modes.{k}") for k, v in md.items()])
        scope = _pairs_mask(mdp, doc["mode_scope"], "mode_scope") if "mode_scope" in doc else None
        return Modes(tuple(md), masks, scope)
    if "mode_scope" in doc:
        raise FdivError("mode_scope: needs modes")
    return None


def _family(doc: Mapping[str, Any], mdp: FiniteMDP, spec: ClassSpec, expert: np.ndarray) -> Any:
    """The factory of the file's ``"family"`` where it is a cosine-softmax one (``None``: the default softmax)."""
    import numpy as np

    from ..parametric import SHARPNESS_MAX, CosineSoftmax

    if "family" not in doc:
        return None
    fd = _object(doc, "family", ("kind", "offsets", "free", "sharpness", "noise", "eps"))
    fkind = inputs.choice("family.kind", fd.get("kind", "softmax"), ("softmax", "cosine_softmax"),
                          case_sensitive=True)
    if fkind == "softmax":
        extra = [k for k in fd if k != "kind"]
        if extra:  # the softmax family has no fields: a value given for one would be ignored silently
            raise inputs.fail(f"family.{extra[0]}", "applies to a cosine_softmax family only", fd[extra[0]])
        return None
    for k in ("offsets", "free"):
        if k not in fd:
            raise inputs.fail(f"family.{k}", "missing from a cosine_softmax family", None, got="nothing")
    offsets = np.asarray(_numbers(fd["offsets"], "family.offsets", 2), dtype=float)
    if offsets.shape != (mdp.n_states, mdp.n_actions):
        raise inputs.fail("family.offsets", f"must be [S][A] = {(mdp.n_states, mdp.n_actions)}",
                          got=f"shape {offsets.shape}")
    if not isinstance(fd["free"], list):
        raise inputs.fail("family.free", "must be a list of states", fd["free"])
    free_list = [_state_index(mdp, s, "family.free") for s in fd["free"]]
    inputs.distinct("family.free", free_list, got=fd["free"])
    free = np.array(free_list, dtype=int)
    sharp = inputs.number("family.sharpness", fd.get("sharpness", 2.5), lo=0.0, hi=SHARPNESS_MAX, lo_open=True)
    noise_name = fd.get("noise", spec.noise)
    fnoise = get_noise(inputs.label("family.noise", noise_name)).name
    feps = check_eps("family.eps", fd.get("eps", spec.eps))
    fam = CosineSoftmax(offsets, free, np.array(expert), sharp, fnoise, feps)  # checks every field again
    return lambda: fam


def _expert_export_name(problem: Problem, taken: tuple[str, ...]) -> str:
    """The name the expert is written under: ``expert`` where that named policy is the expert, else the name
    of a named policy equal to it (a file's ``"expert": "demo"``), never one of ``taken`` (a listed class's)."""
    import numpy as np

    named = problem.named_policies
    same = [k for k, v in named.items() if k not in taken and np.array_equal(v, problem.expert)]
    if "expert" in same or ("expert" not in named and "expert" not in taken):
        return "expert"
    if same:
        return same[0]
    raise FdivError("export: the expert has no name of its own (the names 'expert' and "
                    f"{', '.join(repr(k) for k in list(named)[:5])} belong to other policies)")


def problem_to_json(problem: Problem) -> dict[str, Any]:
    """The JSON document of a whole problem; :func:`load_problem` reads it back to the same problem.

    Policies: the expert (named ``expert``, or the name of the named policy equal to it), and for a
    deterministic class every named policy (a file's, ``uniform``), each under its own name; for a listed
    class exactly the class's policies (the file's others would join the class).  The
    class spec (with its single-option states as ``fixed``), the modes, the
    layout and a cosine-softmax family are written where the problem has them.
    """
    from ..policy import ProductClass

    mdp, pc = problem.mdp, problem.policy_class
    n_listed = 2 if isinstance(pc, ProductClass) else 1 + pc.size
    entries = 4.0 * mdp.nnz if mdp.sparse else float(mdp.n_states) * mdp.n_actions * mdp.n_states
    require("export", (entries + float(mdp.n_states) * mdp.n_actions * n_listed) * PY_FLOAT,
            f"the JSON document of {mdp.n_states} states and {mdp.n_actions} actions")
    spec = problem.class_spec or ClassSpec("listed")
    named = problem.named_policies
    if isinstance(pc, ProductClass) and spec.kind == "deterministic":
        expert_name = _expert_export_name(problem, ())
        # every named policy, each under its own name, in the problem's order
        policies = dict(named) if expert_name in named else {expert_name: problem.expert} | dict(named)
        cls = spec.to_dict() | {"fixed": [s for s, k in enumerate(pc.sizes) if k == 1]}
    else:  # the file's policies other than the expert are the class: exactly the class's, no others
        listed = problem.policies
        expert_name = _expert_export_name(problem, listed.names)
        policies = {expert_name: problem.expert} | {n: listed.pi[i] for i, n in enumerate(listed.names)}
        order = [k for k in named if k in policies]  # the named policies' order where they are these
        policies = {k: policies[k] for k in order + [k for k in policies if k not in order]}
        cls = spec.to_dict() | {"kind": "listed"}
    doc = mdp_to_json(mdp, policies) | {"expert": expert_name, "class": cls}
    if problem.modes is not None:
        doc |= problem.modes.to_dict()
    if problem.layout is not None:
        lay = problem.layout.to_dict()
        doc["layout"] = {k: v for k, v in lay.items() if v is not None}
    fam = problem.family() if problem.family_factory is not None else None
    from ..parametric import CosineSoftmax

    if isinstance(fam, CosineSoftmax):
        doc["family"] = {"kind": "cosine_softmax", "offsets": fam.offsets.tolist(), "free": fam.free.tolist(),
                         "sharpness": fam.sharpness, "noise": fam.noise, "eps": fam.eps}
    return doc


