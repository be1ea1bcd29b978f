"""Check every statement of the paper numerically: ``fdiv check``.

Each :class:`Claim` has a stable id, the statement as the paper makes it, the
divergences it is claimed for, and an ``evaluate(case, divergence)`` that
returns :class:`~tabular_fdiv.analysis.bounds.Sides`.  :func:`run_checks` evaluates
every (claim, divergence) pair over random MDPs and the paper's two
environments, and for every pair that fails searches for a small
counterexample, which it can write as a loadable JSON MDP file.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..divergences import NAMES, get_divergence
from .. import inputs, outputs
from ..errors import FdivError
from ..margins import Margin, compare
from ..mdp import FiniteMDP
from ..occupancy import state_action_distribution
from ..problems.files import load_problem, mdp_to_json, problem_to_json
from ..problems.record import check_int
from . import bounds
from .bounds import Sides
from .check_cases import (RUN_ITERATIONS, RUN_SAMPLES, Case, mismatch_cases, paper_cases, problem_cases,
                          random_case, random_cases)

__all__ = ["Case", "Claim", "CLAIMS", "CLAIM_IDS", "random_cases", "paper_cases", "mismatch_cases", "problem_cases",
           "RUN_ITERATIONS", "RUN_SAMPLES", "RAY", "C_GRID", "ClaimResult", "run_checks",
           "find_counterexample", "write_counterexample", "evaluate_file", "check_report", "check_markdown",
           "DEFAULT_OUT", "MAX_CASES", "check_seed", "check_out_dir", "VIOLATION"]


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
        cases_from: ``"mdp"`` (random MDPs and the paper's environments),
            ``"mismatch"`` (those and the paper's environments without control noise,
            where supports differ), ``"simulation"`` (the claim runs its own experiment
            once) or ``"problem"`` (a run of an algorithm on each of :func:`problem_cases`).
        remarks: ``{divergence: remark}``: pairs where the statement as printed differs from what is
            checked only by notation (e.g. the objective written in ``-V``, whose maximum over the
            discriminator is unchanged); reported as remarks, never as failures.
        errors: ``{divergence or "*": error id}``: the one error a failure of this pair stands for, so that
            statements failing from the same error (the (jsvim) sign, follow-the-leader's cycling) count once.
    """

    id: str
    statement: str
    where: str
    claimed_for: tuple[str, ...] | None
    tested: tuple[str, ...]
    evaluate: Evaluate
    cases_from: str = "mdp"
    remarks: Mapping[str, str] = field(default_factory=dict)
    errors: Mapping[str, str] = field(default_factory=dict)

    def error(self, divergence: str) -> str:
        """The error a failing pair stands for (default: the statement's id)."""
        return self.errors.get(divergence, self.errors.get("*", self.id))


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


def _V(case: Case, salt: int, k: int = 1) -> np.ndarray:
    """``k`` random discriminators ``V[k, S * A]`` (normal, scale 2)."""
    return case.rng(salt).normal(scale=2.0, size=(k, case.mdp.n_states * case.mdp.n_actions))


#: Where the printed-objective lower bound is probed along the ray ``V = t * 1``.
RAY = (1.0, 2.0, 5.0, 10.0, 20.0, 40.0)


def _vim_lower_bound(case: Case, d: str) -> Sides:
    p, q = case.sa()
    Vs = np.vstack([_V(case, 23, 4), np.outer(RAY, np.ones(p.size)), -np.outer(RAY, np.ones(p.size))])
    return bounds.vim_printed_lower_bound(p, q, Vs, d)


def _vim_printed(case: Case, d: str, negate: bool = False) -> Sides:
    p, q = case.sa()
    V = _V(case, 29, 2)
    return bounds.vim_as_printed(p, q, V[0], V[1], d, negate=negate)


def _dagger_bound(case: Case, d: str) -> Sides:
    run = case.trained("dagger")
    return bounds.dagger_no_regret_bound(case.mdp, case.expert, run.policies[:-1])


def _dre(case: Case, d: str, regret: str) -> Sides:
    e = case.trained("dre").extras
    if regret == "premise":
        return bounds.no_regret(np.asarray(e["regret_per_round"]))
    return bounds.dre_guarantee(e["best_rkl"], case.mdp.horizon, e["c"], e["gamma"], e["epsilon_class"],
                                e["regret_per_round"][-1] if regret == "realised" else None)


def _mismatch_sa(case: Case, d: str, which: str) -> Sides:
    p, q = case.sa()
    if which == "finite":
        return _finite_under_mismatch(p, q, d)
    f = bounds.support_mismatch_infinite if which == "infinite" else bounds.support_mismatch_estimator_gap
    return f(p, q, d)


def _finite_under_mismatch(p: np.ndarray, q: np.ndarray, d: str) -> Sides:
    """Section 5 on JS: where either distribution is unsupported (``p > 0 = q`` or ``q > 0 = p`` somewhere) the
    divergence "remains finite": ``lhs`` is 1 where ``D_f(p, q)`` is infinite, 0 where it is finite, against 0."""
    if not np.any(((p > 0) & (q == 0)) | ((q > 0) & (p == 0))):
        return Sides(0.0, 0.0, "==", applicable=False)
    return Sides(0.0 if math.isfinite(float(get_divergence(d)(p, q))) else 1.0, 0.0, "==")


#: The constants ``c`` at which the uniform-convergence lemma's range step is checked.
C_GRID = (0.05, 0.1, 0.2, 0.5, 1.0)


ALL = NAMES
_MDP = "mdp"
_VIM = ("kl", "rkl", "js")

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
          "Theorem, section 4.2 and appendix D", ("rkl",), ALL,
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
          "Eq. (dre_opt), section 4.2 and appendix E", ("rkl",), ("rkl",),
          lambda c, d: bounds.rkl_ratio_upper_bound(c.mdp, c.expert, c.learner, traj=c.traj)),
    Claim("dre-constant-shift", "E_q (g - r)^2 = E_q g^2 - 2 E_p g + E_p r with r = p/q",
          "Lemma (constant shift), appendix E", (), ("-",), _dre_shift),
    Claim("dre-finite-sample", "with probability >= 1 - delta, E_q |g_hat - r| <= (2/c) sqrt(log(2|G|/delta)) N^(-1/4)",
          "Theorem (finite-sample DRE), appendix E", (), ("-",),
          lambda c, d: bounds.dre_finite_sample(c.rng(17), repeats=c.repeats), cases_from="simulation"),
    Claim("vim-objective-derived", "E_p[g_f(V)] - E_q[f*(g_f(V))] = kl: E_p V - E_q exp(V - 1); rkl: -E_p exp(V) + "
          "E_q (1 + V); js: E_p log D + E_q log(1 - D) + 2 log 2; gan: E_p log D + E_q log(1 - D) (D = sigmoid V)",
          "Eq. (fil) with table (fdiv), section 4.1, derived (ours)", ("kl", "rkl", "js", "gan"),
          ("kl", "rkl", "js", "gan"), lambda c, d: bounds.vim_derived(*c.sa(), _V(c, 19)[0], d)),
    Claim("vim-objective-as-printed", "(klvim) E_p V - E_q exp(V - 1); (rklvim) E_p[-exp(-V)] + E_q[-V]; (jsvim) "
          "E_p log D - E_q log(1 - D): each equals E_p[g_f(V)] - E_q[f*(g_f(V))] up to an additive constant",
          "Eqs. (klvim), (rklvim), (jsvim), section 4.1, as printed", _VIM, _VIM, _vim_printed,
          remarks={"rkl": "notation: (rklvim) is rkl's objective written in -V (less 1); the maximum over V, the "
                          "divergence, is unchanged (vim-rkl-as-printed-negated holds)"},
          errors={"js": "jsvim-sign"}),
    Claim("vim-rkl-as-printed-negated", "(ours) (rklvim) is rkl's f-VIM objective in -V: "
          "E_p[-exp(-V)] + E_q[-V] = E_p[g_f(-V)] - E_q[f*(g_f(-V))] - 1",
          "Eq. (rklvim), section 4.1, with V read as -V", ("rkl",), ("rkl",),
          lambda c, d: _vim_printed(c, d, negate=True)),
    Claim("vim-printed-lower-bound", "D_f(p, q) >= the printed objective at every V (as eq. fdiv_lb), "
          "V random and along V = +-t for t up to 40",
          "Eqs. (klvim), (rklvim), (jsvim) = (gail), section 4.1 and appendix C, as printed", _VIM, _VIM,
          _vim_lower_bound, errors={"js": "jsvim-sign"}),
    Claim("js-vim-is-gail", "JS-VIM is exactly GAIL: E_p[g_js(V)] - E_q[f_js*(g_js(V))] = "
          "E_p log D + E_q log(1 - D) + 2 log 2 (GAIL's objective, the gan row, plus a constant)",
          "Section 4.1 (recovering GAIL) and appendix C, derived", ("js",), ("js",),
          lambda c, d: bounds.js_vim_is_gail(*c.sa(), _V(c, 31)[0])),
    Claim("gail-as-printed", "(gail) as printed, E_p log D - E_q log(1 - D), equals GAIL's objective "
          "E_p log D + E_q log(1 - D) up to a constant",
          "Eq. (gail), appendix C, as printed", ("js",), ("js",),
          lambda c, d: bounds.gail_as_printed(*c.sa(), *_V(c, 37, 2)), errors={"js": "jsvim-sign"}),
    Claim("ivim-optimum", "the i-VIM objective E_{s ~ rho_pi}[E_{pi*}[-exp V] + E_pi[V]] is maximised by "
          "V* = log(pi/pi*) (here: J(V*) >= J(V* + delta) for random delta)",
          "Eq. (rkl:action), appendix D", (), ("-",),
          lambda c, d: bounds.ivim_optimum(c.mdp, c.expert, c.learner,
                                           c.rng(41).normal(size=(6, c.mdp.n_states, c.mdp.n_actions)))),
    Claim("ivim-optimal-value", "at V* = log(pi/pi*): T (J(V*) + 1) = D_RKL(rho*(tau), rho(tau))",
          "Eq. (rkl:action) and the RKL theorem, appendix D", (), ("-",),
          lambda c, d: bounds.ivim_optimal_value(c.mdp, c.expert, c.learner, traj=c.traj)),
    Claim("dagger-no-regret-bound", "some DAgger iterate pi has E_{rho_pi} KL(pi*, pi) <= eps_N + gamma_N "
          "(+ O(log T / N), dropped) and TV(rho*(tau), rho_pi(tau)) <= T sqrt(eps_N + gamma_N), "
          "gamma_N the realised average regret",
          "Theorem (DAgger) and the bound after it, appendix C; the toolkit's tabular DAgger", ("tv",), ("tv",),
          _dagger_bound, cases_from="problem"),
    Claim("dre-guarantee", "Algorithm 3: min_n D_RKL(rho*(tau), rho_{pi_n}(tau)) <= "
          "T ((1 + 1/c) gamma + eps_class + o(N)/N), o(N)/N the realised follow-the-leader regret R_N / N",
          "Theorem (interactive DRE), appendix E", ("rkl",), ("rkl",),
          lambda c, d: _dre(c, d, "realised"), cases_from="problem"),
    Claim("dre-guarantee-limit", "Algorithm 3 as N -> inf (o(N)/N -> 0): "
          "min_n D_RKL(rho*(tau), rho_{pi_n}(tau)) <= T ((1 + 1/c) gamma + eps_class)",
          "Theorem (interactive DRE) and the sentence after it, appendix E", ("rkl",), ("rkl",),
          lambda c, d: _dre(c, d, "limit"), cases_from="problem", errors={"rkl": "ftl-cycling"}),
    Claim("dre-ftl-no-regret", "the theorem's premise: follow-the-leader over the class is no-regret, R_N = o(N) "
          f"(here: R grows no faster than n^{bounds.NO_REGRET_EXPONENT} over the run's second half)",
          "Proof of the theorem (interactive DRE), appendix E", (), ("-",),
          lambda c, d: _dre(c, d, "premise"), cases_from="problem", errors={"-": "ftl-cycling"}),
    Claim("dre-uniform-convergence", "with probability >= 1 - delta, for all g in G: "
          "|(1/N) sum v_i(g) - l(g)| <= (2/c^2) sqrt(log(2|G|/delta)/N)",
          "Lemma (uniform convergence), appendix E", (), ("-",),
          lambda c, d: bounds.dre_uniform_convergence(c.rng(43), repeats=c.repeats), cases_from="simulation"),
    Claim("dre-uniform-convergence-range", "|v_i(g)| = |g(x_i)^2 - 2 g(y_i)| <= 1/c^2 for g: Z -> [-1/c, 1/c]",
          "Lemma (uniform convergence), the step before it, appendix E", (), ("-",),
          lambda c, d: bounds.dre_v_range(np.array(C_GRID)), cases_from="simulation"),
    Claim("support-mismatch-infinite", "if p(x) > 0 = q(x) for some x the divergence is infinite "
          "(p, q the state-action distributions; section 5 says it of KL, and of JS the opposite)",
          "Section 5 (mode-covering in KL) and appendix F", ("kl",), ALL,
          lambda c, d: _mismatch_sa(c, d, "infinite"), cases_from="mismatch"),
    Claim("support-mismatch-js-finite", "if either distribution is unsupported (p(x) > 0 = q(x) or vice versa) "
          "the JS divergence remains finite",
          "Section 5 (Jensen-Shannon)", ("js",), ALL,
          lambda c, d: _mismatch_sa(c, d, "finite"), cases_from="mismatch"),
    Claim("support-mismatch-estimator-gap", "(ours, what appendix F's argument shows) E_{x ~ q} f(p/q) misses "
          "exactly the mass where q = 0: D_f(p, q) = E_{x ~ q} f(p(x)/q(x)) + p(q = 0) f'(inf)",
          "Appendix F (divide-by-zero issues with KL and JS), exact", None, ALL,
          lambda c, d: _mismatch_sa(c, d, "gap"), cases_from="mismatch"),
]}

#: The claim ids, in report order.
CLAIM_IDS: tuple[str, ...] = tuple(CLAIMS)


# ------------------------------------------------------------- checking
#: The margin of a statement's relative violation (:meth:`~tabular_fdiv.analysis.bounds.Sides.violation`): a
#: violation within ``bounds.RTOL`` of 0 ties 0 (the statement holds to rounding).
VIOLATION = Margin(rel=0.0, abs=bounds.RTOL, why=f"relative violation within {bounds.RTOL:g}")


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
        """Whether every case's relative violation ties 0 under :data:`VIOLATION` (a violation beyond it fails)."""
        return self.cases > 0 and compare(self.max_violation, 0.0, VIOLATION).order == "tie"

    @property
    def remark(self) -> str | None:
        """The notation remark that stands in for a failure of this pair (:attr:`Claim.remarks`), if any."""
        return self.claim.remarks.get(self.divergence)

    @property
    def error(self) -> str:
        """The error a failure of this pair stands for (:meth:`Claim.error`)."""
        return self.claim.error(self.divergence)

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
                "counterexample": self.counterexample_path, "remark": self.remark,
                "error": None if self.holds else self.error}


def _evaluate(claim: Claim, case: Case, d: str) -> Sides:
    return claim.evaluate(case, d)


def find_counterexample(claim: Claim, d: str, seed: int = 0, *, tries_per_size: int = 300) -> Case | None:
    """The smallest failing case found: sizes (S, A, T) in increasing order, random draws at each.

    Probabilities are then rounded to two decimals (rows renormalised) when the
    rounded case still fails, to make the file readable.
    """
    rng = np.random.default_rng([seed, 99])
    sizes = sorted({(S, A, T) for S in (1, 2, 3) for A in (2, 3) for T in (1, 2, 3)},
                   key=lambda x: (x[0] * x[1] * x[2], x))
    for S, A, T in sizes:
        for k in range(tries_per_size):
            case = random_case(rng, S, A, T, (0.0, 0.35)[k % 2], seed, "search")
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


def claim_ids(claims: Iterable[str]) -> list[str]:
    """Claim ids as given (``--claim``, repeatable): each one of :data:`CLAIM_IDS`, none twice."""
    given = list(claims)
    ids = [inputs.choice("claim", c, CLAIM_IDS, case_sensitive=True) for c in given]
    return inputs.distinct("claim", ids, got=given)


def run_checks(claims: Sequence[str] | None = None, *, cases: int = 200, seed: int = 0,
               progress: Callable[[int, int], None] | None = None) -> list[ClaimResult]:
    """Evaluate every (claim, tested divergence) pair; shrink a counterexample for each failure.

    Args:
        claims: claim ids; ``None`` for all.
        cases: number of random MDPs (the paper's environments come on top).
        seed: seed of the random MDPs and of the counterexample search.
        progress: called as ``progress(done, total)`` after each claim.
    """
    ids = list(CLAIM_IDS) if not claims else claim_ids(claims)
    pool = random_cases(cases, seed) + paper_cases(seed)
    sources: dict[str, Callable[[], list[Case]]] = {
        "mdp": lambda: pool,
        "mismatch": lambda: pool + mismatch_cases(seed),
        "simulation": lambda: [Case(pool[0].mdp, pool[0].expert, pool[0].learner, seed, "simulation",
                                    repeats=max(cases, 1))],
        "problem": lambda: problem_cases(seed),
    }
    built: dict[str, list[Case]] = {}
    results = []
    for k, cid in enumerate(ids):
        claim = CLAIMS[cid]
        if claim.cases_from not in built:
            built[claim.cases_from] = sources[claim.cases_from]()
        for d in claim.tested:
            res = ClaimResult(claim, d)
            for case in built[claim.cases_from]:
                s = _evaluate(claim, case, d)
                if not s.applicable:
                    continue
                res.cases += case.repeats if claim.cases_from == "simulation" else 1
                v = s.violation()
                if v > res.max_violation:
                    res.max_violation, res.worst = v, case
                res.min_slack = min(res.min_slack, s.slack())
            if not res.holds and res.cases:  # a run or a simulation: the failing case itself
                searchable = claim.cases_from in ("mdp", "mismatch")
                res.counterexample = (find_counterexample(claim, d, seed) if searchable else None) or res.worst
            results.append(res)
        if progress:
            progress(k + 1, len(ids))
    return results


def _atomic_write(path: Path, text: str, force: bool = False) -> None:
    """Through the one writer (:mod:`tabular_fdiv.outputs`): atomic, an existing file replaced only with force."""
    outputs.output_dir(path.parent, "out", force=force).file(path.name).write_text(text)


def _problem_doc(case: Case) -> dict[str, Any]:
    """The problem's JSON document with the case's learner named ``learner``.

    A listed class (the bandit's) names the learner's member ``learner`` in place, so the
    class read back is the same list in the same order.
    """
    if case.problem is None:
        raise inputs.fail("case", "has no problem to write", case.label)
    doc = problem_to_json(case.problem)
    pols = doc["policies"]
    if doc["class"]["kind"] == "listed":
        same = [k for k, v in pols.items() if k != "expert" and np.allclose(v, case.learner, rtol=0, atol=1e-12)]
        if not same:
            raise inputs.fail("learner", "must be a member of the listed class", got="a policy outside it")
        doc["policies"] = {("learner" if k == same[0] else k): v for k, v in pols.items()}
    else:
        doc["policies"] = pols | {"learner": np.asarray(case.learner, dtype=float).tolist()}
    return doc


def write_counterexample(result: ClaimResult, out_dir: str | Path, *, force: bool = False) -> str:
    """Write a failing case as a JSON MDP file with policies ``expert`` and ``learner``; return the path."""
    case = result.counterexample
    if case is None:
        raise inputs.fail("counterexample", "there is none to write for this claim", result.claim.id)
    run = ""
    if case.problem is not None and case.run is not None:
        doc = _problem_doc(case)
        run = f"iterations {int(case.run['iterations'])}, samples {int(case.run['samples'])}, "
    else:
        doc = mdp_to_json(case.mdp, {"expert": case.expert, "learner": case.learner})
    doc["name"] = f"counterexample: {result.claim.id} for {result.divergence} ({run}rng seed {case.rng_seed})"
    name = f"{result.claim.id}--{result.divergence}.json"
    path = Path(out_dir) / name
    body = ",\n".join(f"  {json.dumps(k)}: {json.dumps(v)}" for k, v in doc.items())
    _atomic_write(path, "{\n" + body + "\n}\n", force)
    result.counterexample_path = str(path)
    return str(path)


def evaluate_file(claim_id: str, divergence: str, path: str | Path, seed: int | None = None) -> Sides:
    """Evaluate one claim on a JSON MDP file holding policies ``expert`` and ``learner``.

    ``seed`` defaults to the one recorded in the file's name field (for claims
    that draw random features).
    """
    from ..problems.files import load_mdp_json

    claim_id = claim_ids([claim_id])[0]
    mdp, pols = load_mdp_json(path)
    for need in ("expert", "learner"):
        if need not in pols:
            raise inputs.fail("policies", f"must include a policy named {need!r}", sorted(pols))
    if seed is None:
        seed = int(mdp.name.rsplit("seed ", 1)[-1].rstrip(")")) if "seed " in mdp.name else 0
    claim = CLAIMS[claim_id]
    if claim.cases_from != "problem":
        return _evaluate(claim, Case(mdp, pols["expert"], pols["learner"], seed, str(path)), divergence)
    run = {k: int(m.group(1)) for k in ("iterations", "samples")
           if (m := re.search(rf"\b{k} (\d+)", mdp.name))}
    if len(run) < 2:
        raise inputs.fail("name", f"{path} must record the run as '(iterations N, samples M, rng seed K)'", mdp.name)
    problem = load_problem(path)
    return _evaluate(claim, Case(mdp, problem.expert, pols["learner"], seed, str(path), problem=problem, run=run),
                     divergence)


#: Where ``fdiv check`` writes counterexample files unless told otherwise.
DEFAULT_OUT = "counterexamples"

#: The most random MDPs one ``fdiv check`` takes (about 10 a second: hours already).
MAX_CASES = 100_000


def check_seed(seed: Any) -> int:
    """A seed for ``numpy.random.default_rng``: an integer >= 0."""
    return check_int("seed", seed, 0)


def check_out_dir(name: str, out: str | Path) -> Path:
    """An output directory: an existing directory, or a path that can be created as one.

    Refused before anything runs (:func:`tabular_fdiv.outputs.output_dir`, which proves the folder
    writable with a real temporary file): an empty path, an existing file, a path under a file.
    Creates nothing.
    """
    return outputs.output_dir(out, name).path


def check_report(claims: Iterable[str] | None = None, *, cases: int = 200, seed: int = 0,
                 out: str | Path | None = DEFAULT_OUT, force: bool = False,
                 progress: Callable[[int, int], None] | None = None) -> dict[str, Any]:
    """``fdiv check``: every claim over the cases; counterexample files under ``out`` (if given).

    Files are written only after every check has run, each atomically.

    Returns:
        ``{"seed", "cases", "claims": [{"id", "statement", "where", "divergence",
        "claimed", "cases", "holds", "max_violation", "min_slack", "counterexample"}]}``.
    """
    cases = check_int("cases", cases, 1, MAX_CASES)
    seed = check_seed(seed)
    ids = claim_ids(claims) if claims else None
    if out is not None:  # checked before the work, and no counterexample of these claims replaced unless force
        existing = [p.name for cid in (ids or CLAIM_IDS) for p in sorted(Path(out).glob(f"{cid}--*.json"))
                    ] if Path(out).is_dir() else []
        outputs.output_dir(out, "out", force=force, files=existing)
    results = run_checks(ids, cases=cases, seed=seed, progress=progress)
    if out is not None:
        for r in results:
            if r.counterexample is not None:
                write_counterexample(r, out, force=force)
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
            fails = ", ".join((f"{e['divergence']} (notation)" if e.get("remark") else f"**{e['divergence']}**")
                              if e["claimed"] else e["divergence"] for e in entries if not e["holds"])
        n = max(e["cases"] for e in entries)
        rows.append(f"| `{cid}` | {claim.where} | {claimed} | {holds or '-'} | {fails or '-'} | {n} |")
    return "\n".join(rows)

