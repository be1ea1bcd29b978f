"""Check every statement of the paper numerically: ``fdiv check``.

Each :class:`Claim` has a stable id, the statement as the paper makes it, the
divergences it is claimed for, and an ``evaluate(case, divergence)`` that
returns :class:`~tabular_fdiv.bounds.Sides`.  :func:`run_checks` evaluates
every (claim, divergence) pair over random MDPs and the paper's two
environments, and for every pair that fails searches for a small
counterexample, which it can write as a loadable JSON MDP file.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
import json
import math
import os
from pathlib import Path
import tempfile
from typing import Any

import numpy as np

from . import bounds
from .bounds import Sides
from .divergences import NAMES, get_divergence
from .envs import bandit, gridworld, mdp_to_json, random_mdp, random_policies
from .errors import FdivError
from .mdp import FiniteMDP
from .problem import check_int
from .occupancy import Trajectories, enumerate_trajectories, state_action_distribution

__all__ = ["Case", "Claim", "CLAIMS", "CLAIM_IDS", "random_cases", "paper_cases", "ClaimResult", "run_checks",
           "find_counterexample", "write_counterexample", "evaluate_file", "check_report", "check_markdown",
           "DEFAULT_OUT", "MAX_CASES", "check_seed", "check_out_dir"]


@dataclass
class Case:
    """One test instance: an MDP, an expert and a learner, plus per-case random inputs.

    Attributes:
        mdp: the MDP.
        expert, learner: policies ``pi[s, a]``.
        rng: a generator for the claim's own random inputs (features, estimators).
        label: where it came from (``random 17``, ``bandit expert vs M``, ...).
    """

    mdp: FiniteMDP
    expert: np.ndarray
    learner: np.ndarray
    rng_seed: int
    label: str
    repeats: int = 200
    _traj: Trajectories | None = field(default=None, repr=False)

    @property
    def traj(self) -> Trajectories:
        """Trajectories over the union of the two supports (cached); row 0 expert, row 1 learner."""
        if self._traj is None:
            self._traj = enumerate_trajectories(self.mdp, np.stack([self.expert, self.learner]))
        return self._traj

    def rng(self, salt: int) -> np.random.Generator:
        """A generator for one claim's random inputs: the same for the same case and claim."""
        return np.random.default_rng([self.rng_seed, salt])

    def sa(self) -> tuple[np.ndarray, np.ndarray]:
        """Flattened state-action distributions (expert, learner)."""
        both = state_action_distribution(self.mdp, np.stack([self.expert, self.learner]))
        return both[0].ravel(), both[1].ravel()


Evaluate = Callable[[Case, str], Sides]


@dataclass(frozen=True)
class Claim:
    """A statement of the paper, checkable case by case.

    Attributes:
        id: stable identifier (``traj-ge-state-action``, ...).
        statement: the statement, as the paper makes it.
        where: where in the paper.
        claimed_for: divergences the paper claims it for (``None``: every f;
            ``()``: no divergence involved).
        tested: divergences tested (claimed ones and others, to record which fail).
        evaluate: ``evaluate(case, divergence_key) -> Sides``.
        cases_from: ``"mdp"`` (random MDPs and the paper's environments) or
            ``"simulation"`` (the claim runs its own experiment once).
    """

    id: str
    statement: str
    where: str
    claimed_for: tuple[str, ...] | None
    tested: tuple[str, ...]
    evaluate: Evaluate
    cases_from: str = "mdp"


def _phi(case: Case, salt: int) -> np.ndarray:
    return case.rng(salt).normal(size=(case.mdp.n_states, case.mdp.n_actions))


def _log_sum(case: Case, d: str) -> Sides:
    # the lemma per state: p_i = rho*(s, a), q_i = rho(s, a) over the actions a of each state s
    sa = state_action_distribution(case.mdp, np.stack([case.expert, case.learner]))
    return bounds.log_sum(sa[0], sa[1], d)


def _information_loss(case: Case, d: str) -> Sides:
    # a = trajectory, b = its final state: a shared deterministic channel
    t = case.traj
    channel = np.eye(case.mdp.n_states)[t.states[:, -1]]
    return bounds.information_loss(t.prob[0], t.prob[1], channel, d)


def _variational_lb(case: Case, d: str) -> Sides:
    p, q = case.sa()
    div = get_divergence(d)
    phi = div.g_f(case.rng(11).normal(scale=2.0, size=p.shape))
    return bounds.variational_lower_bound(p, q, phi, div)


def _dre_shift(case: Case, d: str) -> Sides:
    p, q = case.sa()
    return bounds.dre_constant_shift(p, q, case.rng(13).uniform(0, 5, size=p.shape))


ALL = NAMES
_MDP = "mdp"

CLAIMS: dict[str, Claim] = {c.id: c for c in [
    Claim("log-sum", "sum_i q_i f(p_i/q_i) >= (sum q_i) f(sum p_i / sum q_i) for non-negative p_i, q_i and convex f",
          "Lemma (generalised log-sum inequality), appendix A", None, ALL, _log_sum),
    Claim("information-loss", "if P(b|a) = Q(b|a) then D_f(P(a), Q(a)) >= D_f(P(b), Q(b))",
          "Lemma (information loss), appendix A", None, ALL, _information_loss),
    Claim("traj-ge-state-action", "D_f(rho*(tau), rho(tau)) >= D_f(rho*(s,a), rho(s,a))",
          "Theorem 1, section 3 and appendix A", None, ALL,
          lambda c, d: bounds.traj_ge_state_action(c.mdp, c.expert, c.learner, d, traj=c.traj)),
    Claim("traj-ge-state", "D_f(rho*(tau), rho(tau)) >= D_f(rho*(s), rho(s))",
          "Corollary of Theorem 1, appendix A", None, ALL,
          lambda c, d: bounds.traj_ge_state(c.mdp, c.expert, c.learner, d, traj=c.traj)),
    Claim("gap-identity", "D_f(P(tau), Q(tau)) - D_f(P(z), Q(z)) = sum_z P(z) D_f(P(tau|z), Q(tau|z))",
          "Corollary (the gap), appendix A", None, ALL,
          lambda c, d: bounds.gap_identity(c.mdp, c.expert, c.learner, d, traj=c.traj)),
    Claim("gap-identity-q-weighted",
          "(ours, a corrected gap for rkl) D_f(P(tau), Q(tau)) - D_f(P(z), Q(z)) = sum_z Q(z) D_f(P(tau|z), Q(tau|z))",
          "Corollary (the gap), appendix A, weighted by Q(z)", ("rkl",), ALL,
          lambda c, d: bounds.gap_identity(c.mdp, c.expert, c.learner, d, weight="q", traj=c.traj)),
    Claim("frequency-counts", "E_tau sum_t phi(s_{t-1}, a_t) = T sum_s rho(s) sum_a pi(a|s) phi(s, a)",
          "Lemma (frequency counts), appendix B", (), ("-",),
          lambda c, d: bounds.frequency_counts(c.mdp, c.learner, _phi(c, 7))),
    Claim("state-tally", "E_tau (1/T) sum_t 1(s_{t-1} = z) = rho(z)",
          "Theorem (average state tally), appendix B", (), ("-",),
          lambda c, d: bounds.state_tally(c.mdp, c.learner)),
    Claim("rkl-equality", "D_RKL(rho*(tau), rho(tau)) = T E_{s ~ rho_pi} D_RKL(pi*(.|s), pi(.|s))",
          "Theorem, section 4.2 and appendix C", ("rkl",), ALL,
          lambda c, d: bounds.rkl_equality(c.mdp, c.expert, c.learner, d, traj=c.traj)),
    Claim("triangle-upper-bound", "for f-divergences with the triangle inequality (TV, squared Hellinger): "
          "D_f(rho*(tau), rho(tau)) <= T E_{s ~ rho_pi} D_f(pi*(.|s), pi(.|s))",
          "Theorem (upper bound), appendix B", ("tv", "hellinger"), ALL,
          lambda c, d: bounds.triangle_upper_bound(c.mdp, c.expert, c.learner, d, traj=c.traj)),
    Claim("dagger-tv-chain", "TV(rho*(tau), rho(tau)) <= T E_{rho_pi} TV(pi*, pi) <= T sqrt(E_{rho_pi} KL(pi*, pi))",
          "Section 4.1 and Theorem (DAgger), appendix C", ("tv",), ("tv",),
          lambda c, d: bounds.dagger_tv_chain(c.mdp, c.expert, c.learner, traj=c.traj)),
    Claim("bc-kl-identity", "KL(rho*(tau), rho(tau)) = T E_{s ~ rho*, a ~ pi*}[log pi*(a|s) - log pi(a|s)]",
          "Eq. (bc), appendix C, with the factor T the derivation implies", ("kl",), ("kl",),
          lambda c, d: bounds.bc_kl_identity(c.mdp, c.expert, c.learner, traj=c.traj)),
    Claim("bc-kl-identity-as-printed", "KL(rho*(tau), rho(tau)) = E_{s ~ rho*, a ~ pi*}[log pi*(a|s) - log pi(a|s)]",
          "Eq. (bc), appendix C, as printed (no factor T)", ("kl",), ("kl",),
          lambda c, d: bounds.bc_kl_identity(c.mdp, c.expert, c.learner, as_printed=True, traj=c.traj)),
    Claim("variational-lower-bound", "D_f(p, q) >= E_p[phi] - E_q[f*(phi)] for every phi (here phi = g_f(V))",
          "Eq. (fdiv_lb), section 4.1", None, ALL, _variational_lb),
    Claim("variational-tightness", "equality in eq. (fdiv_lb) at phi*(x) = f'(p(x)/q(x)) (p, q > 0)",
          "Section 4.1", None, ALL, lambda c, d: bounds.variational_tightness(*c.sa(), d)),
    Claim("rkl-ratio-upper-bound", "D_RKL(rho*(tau), rho(tau)) / T <= E_{s ~ rho_pi} E_{a ~ pi}[pi(a|s)/pi*(a|s) - 1]",
          "Eq. (dre_opt), section 4.2 and appendix D", ("rkl",), ("rkl",),
          lambda c, d: bounds.rkl_ratio_upper_bound(c.mdp, c.expert, c.learner, traj=c.traj)),
    Claim("dre-constant-shift", "E_q (g - r)^2 = E_q g^2 - 2 E_p g + E_p r with r = p/q",
          "Lemma (constant shift), appendix D", (), ("-",), _dre_shift),
    Claim("dre-finite-sample", "with probability >= 1 - delta, E_q |g_hat - r| <= (2/c) sqrt(log(2|G|/delta)) N^(-1/4)",
          "Theorem (finite-sample DRE), appendix D", (), ("-",),
          lambda c, d: bounds.dre_finite_sample(c.rng(17), repeats=c.repeats), cases_from="simulation"),
]}

#: The claim ids, in report order.
CLAIM_IDS: tuple[str, ...] = tuple(CLAIMS)


# ------------------------------------------------------------------ cases
def _random_case(rng: np.random.Generator, S: int, A: int, T: int, sparsity: float, seed: int, label: str) -> Case:
    mdp = random_mdp(rng, S, A, T, sparsity=sparsity)
    expert, learner = random_policies(rng, mdp, 2, sparsity=sparsity)
    return Case(mdp, expert, learner, seed, label)


def random_cases(n: int, seed: int = 0, *, max_states: int = 3, max_actions: int = 3, max_horizon: int = 3) -> list[Case]:
    """``n`` random small MDPs with an expert and a learner; every second one has exact zeros."""
    if int(n) < 0:
        raise FdivError(f"cases: must be >= 0, got {n!r}")
    rng = np.random.default_rng(seed)
    cases = []
    for i in range(int(n)):
        S, A, T = (int(rng.integers(1, m + 1)) for m in (max_states, max_actions, max_horizon))
        A = max(A, 2) if S == 1 else A
        cases.append(_random_case(rng, S, A, T, 0.35 if i % 2 else 0.0, seed * 1_000_003 + i, f"random {i}"))
    return cases


def paper_cases(seed: int = 0) -> list[Case]:
    """The paper's environments: bandit expert vs A and vs M; gridworld (T = 4) expert vs two class members."""
    b = bandit()
    g = gridworld(horizon=4)
    out = [Case(b.mdp, b.expert, b.policies.pi[0], seed, "bandit: expert vs A"),
           Case(b.mdp, b.expert, b.policies.pi[2], seed, "bandit: expert vs M")]
    for name in ("RTL/UUU/URU", "UTU/UUU/UUU"):
        out.append(Case(g.mdp, g.expert, g.policies.pi[g.policies.index(name)], seed, f"gridworld T=4: expert vs {name}"))
    return out


# ------------------------------------------------------------- checking
@dataclass
class ClaimResult:
    """Outcome of one (claim, divergence) pair.

    Attributes mirror the JSON of ``fdiv check``; ``worst`` is the case with the
    largest violation, ``counterexample`` the shrunk failing case (if any) and
    ``counterexample_path`` where it was written.
    """

    claim: Claim
    divergence: str
    cases: int = 0
    max_violation: float = 0.0
    min_slack: float = math.inf
    worst: Case | None = None
    counterexample: Case | None = None
    counterexample_path: str | None = None

    @property
    def holds(self) -> bool:
        return self.cases > 0 and self.max_violation <= bounds.RTOL

    @property
    def claimed(self) -> bool:
        """Whether the paper claims the statement for this divergence."""
        cf = self.claim.claimed_for
        return cf is None or cf == () or self.divergence in cf

    def as_dict(self) -> dict[str, Any]:
        return {"id": self.claim.id, "statement": self.claim.statement, "where": self.claim.where,
                "divergence": None if self.divergence == "-" else self.divergence, "claimed": self.claimed,
                "cases": self.cases, "holds": self.holds, "max_violation": self.max_violation,
                "min_slack": None if math.isinf(self.min_slack) else self.min_slack,
                "counterexample": self.counterexample_path}


def _evaluate(claim: Claim, case: Case, d: str) -> Sides:
    return claim.evaluate(case, d)


def find_counterexample(claim: Claim, d: str, seed: int = 0, *, tries_per_size: int = 300) -> Case | None:
    """The smallest failing case found: sizes (S, A, T) in increasing order, random draws at each.

    Probabilities are then rounded to two decimals (rows renormalised) when the
    rounded case still fails, to make the file readable.
    """
    rng = np.random.default_rng([seed, 99])
    sizes = sorted({(S, A, T) for S in (1, 2, 3) for A in (2, 3) for T in (1, 2, 3)}, key=lambda x: (x[0] * x[1] * x[2], x))
    for S, A, T in sizes:
        for k in range(tries_per_size):
            case = _random_case(rng, S, A, T, (0.0, 0.35)[k % 2], seed, "search")
            s = _evaluate(claim, case, d)
            if s.applicable and not s.holds():
                return _round_case(claim, d, case)
    return None


def _round_case(claim: Claim, d: str, case: Case) -> Case:
    def rnd(x: np.ndarray) -> np.ndarray:
        y = np.round(x, 2)
        bad = y.sum(axis=-1) == 0
        y[bad] = x[bad]
        return y / y.sum(axis=-1, keepdims=True)

    try:
        mdp = FiniteMDP(rnd(case.mdp.P), rnd(case.mdp.rho0), case.mdp.horizon)
        rounded = Case(mdp, rnd(case.expert), rnd(case.learner), case.rng_seed, "rounded")
    except FdivError:
        return case
    s = _evaluate(claim, rounded, d)
    return rounded if s.applicable and not s.holds() else case


def run_checks(claims: Sequence[str] | None = None, *, cases: int = 200, seed: int = 0,
               progress: Callable[[int, int], None] | None = None) -> list[ClaimResult]:
    """Evaluate every (claim, tested divergence) pair; shrink a counterexample for each failure.

    Args:
        claims: claim ids; ``None`` for all.
        cases: number of random MDPs (the paper's environments come on top).
        seed: seed of the random MDPs and of the counterexample search.
        progress: called as ``progress(done, total)`` after each claim.
    """
    ids = list(CLAIM_IDS) if not claims else list(claims)
    for cid in ids:
        if cid not in CLAIMS:
            raise FdivError(f"claim: unknown id {cid!r} (known: {', '.join(CLAIM_IDS)})")
    pool = random_cases(cases, seed) + paper_cases(seed)
    sim = [Case(pool[0].mdp, pool[0].expert, pool[0].learner, seed, "simulation", repeats=max(cases, 1))]
    results = []
    for k, cid in enumerate(ids):
        claim = CLAIMS[cid]
        for d in claim.tested:
            res = ClaimResult(claim, d)
            for case in (sim if claim.cases_from == "simulation" else pool):
                s = _evaluate(claim, case, d)
                if not s.applicable:
                    continue
                res.cases += case.repeats if claim.cases_from == "simulation" else 1
                v = s.violation()
                if v > res.max_violation:
                    res.max_violation, res.worst = v, case
                res.min_slack = min(res.min_slack, s.slack())
            if not res.holds and res.cases and claim.cases_from == "mdp":
                res.counterexample = find_counterexample(claim, d, seed) or res.worst
            results.append(res)
        if progress:
            progress(k + 1, len(ids))
    return results


def _atomic_write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=".json")
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, path)


def write_counterexample(result: ClaimResult, out_dir: str | Path) -> str:
    """Write a failing case as a JSON MDP file with policies ``expert`` and ``learner``; return the path."""
    case = result.counterexample
    if case is None:
        raise FdivError(f"counterexample: none for {result.claim.id}")
    doc = mdp_to_json(case.mdp, {"expert": case.expert, "learner": case.learner})
    doc["name"] = f"counterexample: {result.claim.id} for {result.divergence} (rng seed {case.rng_seed})"
    name = f"{result.claim.id}--{result.divergence}.json"
    path = Path(out_dir) / name
    body = ",\n".join(f"  {json.dumps(k)}: {json.dumps(v)}" for k, v in doc.items())
    _atomic_write(path, "{\n" + body + "\n}\n")
    result.counterexample_path = str(path)
    return str(path)


def evaluate_file(claim_id: str, divergence: str, path: str | Path, seed: int | None = None) -> Sides:
    """Evaluate one claim on a JSON MDP file holding policies ``expert`` and ``learner``.

    ``seed`` defaults to the one recorded in the file's name field (for claims
    that draw random features).
    """
    from .envs import load_mdp_json

    if claim_id not in CLAIMS:
        raise FdivError(f"claim: unknown id {claim_id!r} (known: {', '.join(CLAIM_IDS)})")
    mdp, pols = load_mdp_json(path)
    for need in ("expert", "learner"):
        if need not in pols:
            raise FdivError(f"policies: the file needs a policy named {need!r}")
    if seed is None:
        seed = int(mdp.name.rsplit("seed ", 1)[-1].rstrip(")")) if "seed " in mdp.name else 0
    return _evaluate(CLAIMS[claim_id], Case(mdp, pols["expert"], pols["learner"], seed, str(path)), divergence)


#: Where ``fdiv check`` writes counterexample files unless told otherwise.
DEFAULT_OUT = "counterexamples"

#: The most random MDPs one ``fdiv check`` takes (about 10 a second: hours already).
MAX_CASES = 100_000


def check_seed(seed: Any) -> int:
    """A seed for ``numpy.random.default_rng``: an integer >= 0."""
    return check_int("seed", seed, 0)


def check_out_dir(name: str, out: str | Path) -> Path:
    """An output directory: an existing directory, or a path that can be created as one.

    Refused before anything runs: an existing file, or a path under a file.
    Creates nothing.
    """
    path = Path(out)
    if not str(out):
        raise FdivError(f"{name}: must name a directory, got {str(out)!r}")
    if path.exists():
        if not path.is_dir():
            raise FdivError(f"{name}: {path} exists and is not a directory; choose a directory")
        existing = path
    else:
        existing = next((a for a in path.parents if a.exists()), Path("."))
        if not existing.is_dir():
            raise FdivError(f"{name}: {existing} is not a directory, so {path} cannot be created")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise FdivError(f"{name}: {existing} is not writable")
    return path


def check_report(claims: Iterable[str] | None = None, *, cases: int = 200, seed: int = 0,
                 out: str | Path | None = DEFAULT_OUT,
                 progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """``fdiv check``: every claim over the cases; counterexample files under ``out`` (if given).

    Files are written only after every check has run, each atomically.

    Returns:
        ``{"seed", "cases", "claims": [{"id", "statement", "where", "divergence",
        "claimed", "cases", "holds", "max_violation", "min_slack", "counterexample"}]}``.
    """
    cases = check_int("cases", cases, 1, MAX_CASES)
    seed = check_seed(seed)
    ids = list(claims) if claims else None
    for cid in ids or ():
        if cid not in CLAIMS:
            raise FdivError(f"claim: unknown id {cid!r} (known: {', '.join(CLAIM_IDS)})")
    if out is not None:
        check_out_dir("out", out)
    results = run_checks(ids, cases=cases, seed=seed, progress=progress)
    if out is not None:
        for r in results:
            if r.counterexample is not None:
                write_counterexample(r, out)
    return {"seed": int(seed), "cases": int(cases), "claims": [r.as_dict() for r in results]}


def check_markdown(report: dict[str, Any]) -> str:
    """The README's table: one row per claim, the divergences it holds and fails for."""
    rows = ["| claim | where | claimed for | holds for | fails for | cases |", "|---|---|---|---|---|---|"]
    by_id: dict[str, list[dict[str, Any]]] = {}
    for c in report["claims"]:
        by_id.setdefault(c["id"], []).append(c)
    for cid, entries in by_id.items():
        claim = CLAIMS[cid]
        cf = claim.claimed_for
        claimed = "every f" if cf is None else (", ".join(cf) if cf else "(no divergence)")
        if entries[0]["divergence"] is None:
            holds, fails = ("yes", "") if entries[0]["holds"] else ("", "**fails**")
        else:
            holds = ", ".join(e["divergence"] for e in entries if e["holds"])
            fails = ", ".join(f"**{e['divergence']}**" if e["claimed"] else e["divergence"]
                              for e in entries if not e["holds"])
        n = max(e["cases"] for e in entries)
        rows.append(f"| `{cid}` | {claim.where} | {claimed} | {holds or '-'} | {fails or '-'} | {n} |")
    return "\n".join(rows)
