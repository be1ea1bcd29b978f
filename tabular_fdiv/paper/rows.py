"""The claims table, one :class:`~tabular_fdiv.paper.claims.PaperClaim` record per row, in the table's order.

Adding a reproduced claim: one record in :data:`ROWS` (its study, stage, figures, README block and rule).
Every comparison inside a study goes through :mod:`tabular_fdiv.margins`; a tie decides nothing.
"""

from __future__ import annotations

from collections.abc import Iterable
import math
from typing import Any

from ..margins import compare_interval
from . import appendix_studies, h3, studies
from .claims import PaperClaim, StudyContext, register
from .readings import Outcome

__all__ = ["ROWS", "statement_tally"]

#: The defaults of ``fdiv h3 --iterations``: a claim's command spells out a setting that differs from them.
_H3_ITERATIONS = 200


def _flag(name: str, value: Any, default: Any) -> str:
    return "" if value == default else f" {name} {value}"


def _e(x: float) -> str:
    return "never" if math.isinf(x) else f"{x:.6f}"


def _ties(v: dict[str, Any]) -> str:
    n = v["readings"]["ties"]
    return f"; {n} reading{'s' if n != 1 else ''} tied (decide nothing)" if n else ""


def _default(v: dict[str, Any]) -> dict[str, Any]:
    return next(o for o in v["outcomes"] if o["default"])


# ------------------------------------------------------------------ H1
def _h1_bandit_measured(ctx: StudyContext, v: dict[str, Any]) -> str:
    best = _default(v)["measured"]["optimum"]
    return (f"RKL {best['rkl']}, JS {best['js']}, KL {best['kl']} (uniform noise, state-action level; optima "
            f"tied under the exact margin shown with =)")


def _h1_grid_measured(ctx: StudyContext, v: dict[str, Any]) -> str:
    from .h1 import gridworld_reading

    d = ctx.data
    gr = gridworld_reading(d["grid_problem"], d["h1_grid"])
    st, cm = gr["start_actions"], gr["centre_mass"]
    through = ("JS's and KL's 'up' enters the centre" if gr["through_centre"] else
               "'up' does not enter the centre" if gr["labels_match"] else "no optimum starts into the centre")
    outs = v["outcomes"]
    labels = sum(bool(o["measured"]["labels_match"]) for o in outs)
    readings = f"the labels match under {labels} of {len(outs)} readings{_last_step_up(gr, outs)}"
    return (f"start actions RKL {st['rkl']}, JS {st['js']}, KL {st['kl']} (each tied with its mirror); mass on the "
            f"centre {cm['rkl']:.3f} / {cm['js']:.3f} / {cm['kl']:.3f} vs the expert's {gr['expert_centre_mass']:.3f}: "
            f"labels {'match' if gr['labels_match'] else 'differ'}, {through}; {readings}")


def _last_step_up(gr: dict[str, Any], outs: list[dict[str, Any]]) -> str:
    """How the optima and start actions change under the reading whose expert's last step is 'up' ("" if none)."""
    last = next((o for o in outs if o["reading"].get("last_step") == "up"), None)
    if last is None:
        return ""
    m = last["measured"]
    return (f"; with the expert's last step 'up' the optima change (RKL {gr['optima']['rkl']} -> "
            f"{m['optima']['rkl']}), start actions RKL {m['start_actions']['rkl']}, JS {m['start_actions']['js']}")


def _control_noise_measured(ctx: StudyContext, v: dict[str, Any]) -> str:
    sp = ctx.data["switch_points"]
    fm = {k: sp.first("uniform", k) for k in ("rkl", "js", "kl")}
    by = {(o["reading"]["noise"], o["reading"]["strongly"]): o for o in v["outcomes"]}
    thr = ", ".join(f"{t:g}: {'holds' if by[('uniform', t)]['holds'] else 'fails'}" for t in studies.STRONG_SHARES)
    none = by[("none", studies.STRONG_SHARES[0])]["measured"]["parts"]
    return (f"exact switch points (uniform noise): first eps0 where M is optimal: KL {_e(fm['kl'])}, "
            f"JS {_e(fm['js'])}, RKL {_e(fm['rkl'])}; KL picks M on {sp.share('uniform', 'kl'):.0%} and RKL A on "
            f"{max(sp.share('uniform', 'rkl', 'A'), sp.share('uniform', 'rkl', 'B')):.0%} of [0, 0.5]; under uniform "
            f"noise by the threshold of 'strongly' {thr}; noise none: RKL "
            f"{'leaves' if none['rkl_leaves_A_at_high_noise'] else 'never leaves'} A (the clause 'except at high "
            f"control noise' {'holds' if none['rkl_leaves_A_at_high_noise'] else 'fails'})")


# ------------------------------------------------------------------ H2
def _h2_outcomes(ctx: StudyContext) -> list[Outcome]:
    """H2's readings with every cell decided by its interval (:func:`~tabular_fdiv.margins.compare_interval`): an
    interval that contains 0 is a tie, which decides nothing."""
    from ..margins import all_of

    out = []
    for o in ctx.data["h2_study"].outcomes:
        cells = {k: compare_interval(d["ci"], 0.0, value=d["value"]).means("less")
                 for k, d in o.measured["diff"].items()}
        out.append(Outcome.of(o.reading, o.default, all_of(cells.values()), dict(o.measured) | {"cells": cells}))
    return out


def _h2_measured(ctx: StudyContext, v: dict[str, Any]) -> str:
    from .h2 import h2_summary

    s = ctx.settings
    h2 = h2_summary(ctx.data["h2"])
    b = {k: h2[k]["mean_relative_bias"] for k in ("kl", "rkl", "js")}
    study = ctx.data["h2_study"]
    dflt = _default(v)
    cells = "; ".join(f"{k} - rkl {d['value']:+.3f} [{d['ci'][0]:+.3f}, {d['ci'][1]:+.3f}]"
                      for k, d in dflt["measured"]["diff"].items())
    return (f"default reading ({v['default']}): {cells or 'see the H2 table'} (95% bootstrap over repetitions, seeds "
            f"{', '.join(map(str, study.settings['seeds']))}; an interval containing 0 is a tie); the estimate run "
            f"of the figure: {s['h2_estimator']} estimator, N = {s['h2_samples']}, mean relative bias KL "
            f"{b['kl']:+.3f}, RKL {b['rkl']:+.3f}, JS {b['js']:+.3f}")


# ------------------------------------------------------------------ H3
def _h3_env(env: str) -> PaperClaim:
    key = "h3_bandit" if env == "bandit" else "h3_grid"
    seeds_key = "h3_seeds_bandit" if env == "bandit" else "h3_seeds_grid"

    def measured(ctx: StudyContext, v: dict[str, Any]) -> str:
        r, study = ctx.data[key], ctx.data["h3_basins"][env]
        dflt = next(row for row in study["rows"] if row["default"])
        basin = {k: dflt["divergences"][k]["collapsed"] for k in ("rkl", "js", "kl")}
        runs = "; ".join(f"{a.split('-')[0].upper()} {r[a]['collapsed']:.0%} [{r[a]['collapsed_ci'][0]:.0%}, "
                         f"{r[a]['collapsed_ci'][1]:.0%}]" for a in ("rkl-vim", "js-vim", "kl-vim"))
        label = "" if study["slice"] is None else " (a one-dimensional slice of the family)"
        return (f"exact basins of the gradient flow{label}, default reading ({study['default']}): share of initial "
                f"angles ending collapsed RKL {basin['rkl']:.3f}, JS {basin['js']:.3f}, KL {basin['kl']:.3f}; "
                f"{ctx.settings[seeds_key]} exact f-VIM runs (noisy learner), collapsed with Wilson 95%: {runs}")

    def command(ctx: StudyContext) -> str:
        s = ctx.settings
        return (f"python examples/h3_table.py; fdiv h3 --env {env} --seeds {s[seeds_key]}"
                + _flag("--iterations", s["h3_iterations"], _H3_ITERATIONS))

    return PaperClaim(
        f"h3-{env}", f"Table 1 ({'c' if env == 'bandit' else 'd'}), section 6.1",
        "RKL-VIM's policy-gradient optimum collapses to one mode; JS-VIM's and KL-VIM's do not",
        "exact basins: RKL's collapsed share above 1/2, JS's and KL's below (margin 1e-9)",
        study=lambda ctx: ctx.data["h3_basins"][env]["claims"]["h3-collapse"]["outcomes"],
        measured=measured, command=command, stage="other readings",
        figures=("table1", "h3-basins", "h3-landscape-bandit"), readme="h3-basins")


def _local_measured(ctx: StudyContext, v: dict[str, Any]) -> str:
    m = _default(v)["measured"]
    loc = m["local"]
    return (f"bandit, exact basins, default reading: share of initial angles ending in a minimum that is not global: "
            f"KL {loc['kl']:.3f}, JS {loc['js']:.3f}, RKL {loc['rkl']:.3f} (KL - RKL {m['kl_minus_rkl']:+.3f}, "
            f"JS - RKL {m['js_minus_rkl']:+.3f}); margin readings exact (1e-9) and 0.01 of the angles{_ties(v)}")


def _both_measured(ctx: StudyContext, v: dict[str, Any]) -> str:
    outs = v["outcomes"]
    col = sum(o["measured"]["collapse"] is True for o in outs)
    loc = sum(o["measured"]["local_minima"] is True for o in outs)
    return (f"over the {len(outs)} basin readings of the bandit and the gridworld slice: RKL collapses (and JS, KL do "
            f"not) under {col}, KL and JS have more local minima than RKL under {loc}, both at once under "
            f"{v['readings']['holds']}{_ties(v)}")


# ------------------------------------------------------------------ appendix (a tally of statements)
def _appendix_row(ctx: StudyContext) -> dict[str, Any]:
    s, checks = ctx.settings, ctx.data["checks"]
    t = statement_tally(checks)
    errors = "; ".join(f"{e} ({', '.join(pairs)})" for e, pairs in t["errors"].items()) or "none"
    remarks = ", ".join(t["remarks"]) or "none"
    n, k = t["statements"], t["statements_hold"]
    v = "holds" if k == n else ("partly" if k else "does not hold")
    return {"measured": f"{k} of {n} statements hold on {s['check_cases']} random MDPs (claimed pairs: "
                        f"{t['pairs_hold']} of {t['pairs']}); {len(t['errors'])} distinct errors: {errors}; notation "
                        f"remarks (not failures): {remarks}",
            "verdict": v, "readings": {"total": n, "holds": k, "decided": n, "ties": 0},
            "where_holds": "every statement" if k == n else f"all but {n - k}", "default_reading": "as stated",
            "outcomes": []}


def statement_tally(results: Iterable[Any]) -> dict[str, Any]:
    """The claimed pairs counted by distinct statement and by distinct error.

    A statement holds when every pair the paper claims it for holds, a pair with a notation remark
    (:attr:`Claim.remarks`) aside; a failing pair stands for one error (:meth:`Claim.error`), so one error
    behind several statements (or several divergences) counts once.

    Returns:
        ``{"statements": n, "statements_hold": k, "pairs": n, "pairs_hold": k, "remarks": ["id (div)"],
        "errors": {error id: ["id (div)", ...]}, "failing_statements": [id]}``.
    """
    claimed = [r for r in results if r.claimed]
    by_id: dict[str, list[Any]] = {}
    for r in claimed:
        by_id.setdefault(r.claim.id, []).append(r)
    remarks = [f"{r.claim.id} ({r.divergence})" for r in claimed if not r.holds and r.remark]
    failing = [r for r in claimed if not r.holds and not r.remark]
    errors: dict[str, list[str]] = {}
    for r in failing:
        errors.setdefault(r.error, []).append(f"{r.claim.id} ({r.divergence})")
    bad = sorted({r.claim.id for r in failing})
    return {"statements": len(by_id), "statements_hold": len(by_id) - len(bad), "pairs": len(claimed),
            "pairs_hold": sum(r.holds for r in claimed), "remarks": remarks, "errors": errors,
            "failing_statements": bad}


def _appendix_command(ctx: StudyContext) -> str:
    s = ctx.settings
    return f"fdiv check --cases {s['check_cases']}" + _flag("--seed", s["seed"], 0)


# ------------------------------------------------------------------ DAgger
def _dagger_measured(ctx: StudyContext, v: dict[str, Any]) -> str:
    dx, ds = ctx.data["dagger"], ctx.data["dagger_search"]

    def nums(ex: Any) -> str:
        return "; ".join(f"{label} {o['leaves']:.3f} vs {o['stays']:.3f}" for label, o in
                         (("log-loss", ex.log_loss), ("T E[TV]", ex.dagger_tv), ("trajectory TV", ex.tv),
                          ("trajectory RKL", ex.rkl)))

    found = (f"the log-loss prefers leaving while RKL prefers staying for wobble in [{ds.window[0]:.4f}, "
             f"{ds.window[1]:.4f}] (at {ds.wobble:.4f}: {nums(ds.example)})" if ds.example is not None else
             "no wobble has the log-loss prefer leaving while RKL prefers staying")
    return (f"default: DAgger's log-loss (appendix C's objective); wobble {dx.params['sloppy_wobble']:g}, leaves vs "
            f"stays: {nums(dx)}; search over the wobble: {found}")


def _identity_measured(ctx: StudyContext, v: dict[str, Any]) -> str:
    by = {(o["reading"]["states"], o["reading"]["instances"]): o["measured"] for o in v["outcomes"]}
    own = by[("learner's own", "random")]
    cx = own["counterexample"]
    ce = ("" if cx is None else f" (first: random MDP {cx['instance']}, S={cx['states']}, A={cx['actions']}, "
          f"T={cx['horizon']}: argmin log-loss {cx['argmin_log_loss']} vs argmin KL {cx['argmin_kl']})")
    fixed = by[("fixed", "random")]
    return (f"the two objectives differ by E_{{s~rho_pi}}[H(pi*(.|s))] (residual {own['identity_residual']:.1e}); "
            f"argmins differ on {own['argmins_differ']} of {own['instances']} random MDPs under the learner's own "
            f"states{ce}; on {fixed['argmins_differ']} under a fixed state distribution (one DAgger iteration) and "
            f"on none with the expert's entropy equal across states or on the bandit")


# ------------------------------------------------------------------ the cartoon
def _crash_measured(ctx: StudyContext, v: dict[str, Any]) -> str:
    st = ctx.data["steering"]
    return (f"P(steer into the obstacle): KL fit {st.crash['kl']:.2f}, JS {st.crash['js']:.2f}, "
            f"RKL {st.crash['rkl']:.2f} (learner width {st.width}; rule: KL over {studies.CRASH_LEVEL}, "
            f"RKL below KL, margin relative 1e-6 of the fits){_ties(v)}")


def _covering_measured(ctx: StudyContext, v: dict[str, Any]) -> str:
    st = ctx.data["steering"]
    js = st.means["js"]
    side = abs(js) >= 0.3
    return (f"on the toolkit's cartoon fit JS's mean sits at {js:+.3f} (the modes at +-0.6), P(obstacle) "
            f"{st.crash['js']:.2f} against KL's {st.crash['kl']:.2f}: "
            f"JS {'collapses onto a mode' if side else 'covers'}"
            + ("; this contradicts section 1's 'both JS and KL ... mode-covering' and the paper's Fig. 2 caption "
               "'KL/JS mode covering' (section 5's own JS paragraph: 'may fall into either behavior class')"
               if side else ""))


# ------------------------------------------------------------------ appendix studies
def _eps_measured(ctx: StudyContext, v: dict[str, Any]) -> str:
    m = _default(v)["measured"]
    return (f"interactive DRE on the bandit (samples 100,000, seed 0): epsilon_class {m['epsilon_class']:+.4f}; "
            f"with pi* added to the class min(epsilon_class, 0) = {m['epsilon_class_with_expert']:+.4f} "
            f"(l_n(pi*) = 0): 'equals 0' fails, 'at most 0' holds; 'equals 0' holds under "
            f"{sum(1 for o in v['outcomes'] if o['holds'] and o['reading']['statement'] == 'equals 0')} of "
            f"{sum(1 for o in v['outcomes'] if o['reading']['statement'] == 'equals 0')} runs (where every iterate "
            f"is the expert's best response)")


def _ivim_measured(ctx: StudyContext, v: dict[str, Any]) -> str:
    def cell(o: dict[str, Any]) -> str:
        m = o["measured"]
        return (f"{o['reading']['env']} N={o['reading']['n']}: i-VIM {m['ivim_rel_sd']:.3f} vs RKL-VIM "
                f"{m['rkl_vim_rel_sd']:.3f} (ratio {m['ratio']:.2f} [{m['ratio_ci'][0]:.2f}, {m['ratio_ci'][1]:.2f}])")

    return ("relative standard deviation of each objective's estimate at its optimal discriminator, same learner "
            "samples, 200 repetitions, 95% bootstrap: " + "; ".join(cell(o) for o in v["outcomes"]) + _ties(v))


# ------------------------------------------------------------------ MuJoCo
def _mujoco_row(ctx: StudyContext) -> dict[str, Any]:
    from .mujoco_rows import mujoco_row

    return mujoco_row(ctx.data.get("mujoco_runs") or [])


def _alpha_row(ctx: StudyContext) -> dict[str, Any]:
    from .mujoco_rows import alpha_row

    return alpha_row(ctx.data.get("mujoco_root"))


def _weighting_row(ctx: StudyContext) -> dict[str, Any]:
    from .mujoco_rows import weighting_row

    return weighting_row(ctx.data.get("mujoco_runs") or [])


def _sluggish_row(ctx: StudyContext) -> dict[str, Any]:
    from .mujoco_rows import sluggish_row

    return sluggish_row(ctx.data.get("mujoco_runs") or [])


def _cartoon_fits(ctx: StudyContext) -> dict:
    return ctx.data.get("cartoon_fits") or {}


_STUDY_CMD = "python -c 'from tabular_fdiv.paper.claims import run_claim; print(run_claim(\"{id}\")[\"measured\"])'"

#: The claims table, in order.
ROWS: tuple[PaperClaim, ...] = (
    PaperClaim("h1-bandit", "Table 1 (a), section 6.1", "RKL's optimum collapses (A); JS and KL pick M (eps0 = 0.28)",
               "exact optima (tied under relative 1e-9): RKL's in {A, B}, JS's and KL's {M}",
               study=lambda ctx: studies.h1_bandit_study(), measured=_h1_bandit_measured,
               command="fdiv enumerate --env bandit --eps 0.28", figures=("table1", "bandit-expert"),
               readme="h1-bandit"),
    PaperClaim("h1-gridworld", "Table 1 (b), section 6.1",
               "RKL's optimum goes Right (one mode); JS and KL go Up (interpolate through the centre)",
               "h1.GRIDWORLD_RULE over the exact optima's start actions",
               study=lambda ctx: studies.h1_gridworld_study(ctx.quick, progress=ctx.progress),
               measured=_h1_grid_measured, command="fdiv enumerate --env gridworld --divergence rkl,js,kl",
               stage="H1 gridworld readings", figures=("table1", "h1-gridworld-readings"), readme="gridworld-readings"),
    PaperClaim("control-noise", "Fig. (control noise), section 6.1",
               "RKL strongly prefers A (except at high control noise), KL strongly prefers M, JS between",
               "switch points in the order KL < JS < RKL; KL on M and RKL on A over the threshold's share of [0, 0.5]; "
               "RKL leaves A below 0.5 (the exception); margin relative 1e-9, absolute 1e-12",
               study=lambda ctx: studies.control_noise_study(ctx.data["switch_points"]),
               measured=_control_noise_measured,
               command="fdiv sweep --env bandit --exact --divergence rkl,js,kl",
               figures=("control-noise", "control-noise-switch-points"), readme="switch-points"),
    PaperClaim("h2", "Fig. (true vs estimated), section 6.1",
               "sample estimates of KL and JS underestimate the divergence more than RKL's",
               "per reading, each of kl - rkl and js - rkl below 0 by its 95% bootstrap interval (containing 0: a tie)",
               study=_h2_outcomes, measured=_h2_measured, stage="H2 readings",
               command=lambda ctx: "python examples/h2_table.py" + (" --quick" if ctx.quick else ""),
               figures=("h2-true-vs-estimated", "h2-matrix"), readme="h2"),
    _h3_env("bandit"),
    _h3_env("gridworld"),
    PaperClaim("h3-local-minima", "hypothesis H3, section 6",
               "the landscape for KL and JS is more susceptible to local minima than RKL's",
               "KL's and JS's local-minimum basin shares each above RKL's beyond the margin (exact 1e-9; or 0.01)",
               study=lambda ctx: h3.local_minima_outcomes(
                   ctx.data["h3_basins"]["bandit"]),
               measured=_local_measured, command="python examples/h3_table.py",
               figures=("h3-basins", "h3-landscape-bandit"), readme="h3-basins"),
    PaperClaim("h3", "hypothesis H3 with Table 1 (c, d), section 6.1",
               "both halves of H3 at once: RKL-VIM collapses while JS/KL-VIM do not, and KL and JS are more "
               "susceptible to local minima than RKL",
               "h3-collapse and h3-local-minima both hold at the same basin reading (margin 1e-9)",
               study=lambda ctx: h3.h3_both_outcomes(
                   [ctx.data["h3_basins"]["bandit"], ctx.data["h3_basins"]["gridworld"]]),
               measured=_both_measured, command="python examples/h3_table.py --basins", figures=("h3-basins",),
               readme="h3-basins"),
    PaperClaim("appendix", "appendix A-F", "every lemma, theorem and corollary as stated",
               "a statement holds when every pair it is claimed for holds (relative violation within 1e-10); errors "
               "counted once, notation remarks apart",
               row=_appendix_row, command=_appendix_command, stage="appendix checks", readme="check"),
    PaperClaim("dagger-counterexample", "appendix C, Fig. (problem with DAgger)",
               "DAgger's objective can prefer a learner that leaves the track and imitates off it; RKL penalises it",
               "the objective smaller for the learner that leaves and trajectory RKL larger (relative 1e-9)",
               study=lambda ctx: studies.dagger_study(ctx.data["dagger"], ctx.data["dagger_search"]),
               measured=_dagger_measured, command="python -m tabular_fdiv.paper.studies dagger",
               figures=("dagger-counterexample",), readme="dagger"),
    PaperClaim("dagger-identity", "appendix C (DAgger's problem)",
               "argmin E_{s~rho_pi, a~pi*}[-log pi(a|s)] = argmin E_{s~rho_pi}[KL(pi*(.|s) || pi(.|s))]",
               "the two argmin sets equal (exact margin) on every brute-forced instance",
               study=lambda ctx: appendix_studies.dagger_identity_study(),
               measured=_identity_measured, command=_STUDY_CMD.format(id="dagger-identity")),
    PaperClaim("intro-bc-crashes", "Fig. 1, section 1",
               "behaviour cloning (KL) interpolates between the modes and crashes into the obstacle",
               f"KL's P(obstacle) above {studies.CRASH_LEVEL} and RKL's below KL's (margin relative 1e-6 of the fits)",
               study=lambda ctx: studies.steering_study(_cartoon_fits(ctx)), measured=_crash_measured,
               command="python -c 'from tabular_fdiv.paper.experiments import *; print(steering_fits().crash)'",
               figures=("intro-steering",)),
    PaperClaim("js-covers-modes", "section 1 and Fig. 2",
               "both JS and KL exhibit a mode-covering behavior and interpolate across the modes",
               "JS's fitted mean nearer 0 than either mode and its P(obstacle) above 0.3, as KL's (margin 1e-6)",
               study=lambda ctx: studies.js_covering_study(_cartoon_fits(ctx)), measured=_covering_measured,
               command="python -c 'from tabular_fdiv.paper.experiments import *; print(steering_fits().means)'",
               figures=("cartoon-modes",)),
    PaperClaim("epsilon-class", "appendix E (after Algorithm 3)", "if pi* is in the class, epsilon_class = 0",
               "epsilon_class of the class with pi* added ties 0 (exact margin)",
               study=lambda ctx: appendix_studies.epsilon_class_study(),
               measured=_eps_measured, command="fdiv train --env bandit --algo dre --samples 100000 --seed 0 --json"),
    PaperClaim("ivim-easier", "section 4.2", "i-VIM's estimator is far easier to approximate than RKL-VIM's",
               "the 95% interval of i-VIM's relative spread over RKL-VIM's below 1 (containing 1: a tie)",
               study=lambda ctx: appendix_studies.ivim_variance_study(),
               measured=_ivim_measured, command=_STUDY_CMD.format(id="ivim-easier")),
    PaperClaim("mujoco", "Fig. (MuJoCo), section 6.2",
               "RKL-VIM higher than GAIL on Ant, Hopper, HalfCheetah; similar on Humanoid, Reacher, Walker2d",
               "per task, the final-return difference's interval over seeds (undecided where a run has not converged)",
               row=_mujoco_row, command="fdiv mujoco compare --results results/mujoco/main", figures=("mujoco",),
               readme="mujoco"),
    PaperClaim("mujoco-alpha", "section 6.2",
               "without the true reward (alpha = 0) the learner gets stuck at saddle points; alpha = 0.2 converges",
               "per task and divergence, alpha 0.2 - alpha 0 final-return interval",
               row=_alpha_row,
               command="fdiv mujoco ablation --results results/mujoco/alpha0 --baseline results/mujoco/main",
               readme="mujoco"),
    PaperClaim("mujoco-weighting", "section 6.2",
               "RKL heavily upweights states that the expert visits over the states that the learner visits",
               "per task, RKL's expert-over-learner weighting ratio above JS's by Welch's 95% interval over seeds",
               row=_weighting_row, command="fdiv mujoco weights --results results/mujoco/main", readme="mujoco"),
    PaperClaim("mujoco-sluggish", "section 6.2", "RKL-VIM is slightly more sluggish (e.g. Ant)",
               "per task, RKL's steps to 90% of its own final gain above JS's by Welch's 95% interval (default: Ant)",
               row=_sluggish_row, command="fdiv mujoco compare --results results/mujoco/main", readme="mujoco"),
)

for _c in ROWS:
    register(_c, replace=True)
