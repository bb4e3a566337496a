//! One vehicle's plan from its terms (ECS-free): the QP, the optional SQP refinement passes
//! (spec §3.6), the plan's rollout, and each term's cost at the applied accelerations.

use glam::DVec3;

use super::{PlanOutcome, PlannerParams, PlannerSolver, PlannerTerm, QpBuilder, TermContext};

/// One worker's buffers for [`solve_with_sqp`] and [`price_terms`], reused across vehicles.
#[derive(Default)]
pub struct SqpScratch {
    /// Rebuilds each term to price it at the chosen plan: a builder per term, so that each
    /// keeps its own term's Hessian from one vehicle and tick to the next.
    pricing: Vec<QpBuilder>,
    /// The priced solution (stacked per axis).
    x: Vec<f64>,
    /// The linearisation the accepted SQP pass was solved about.
    relinearized: Vec<DVec3>,
    /// The next pass's linearisation.
    candidate: Vec<DVec3>,
    /// Whether the solver's builder holds the terms about the linearisation
    /// [`price_terms`] prices about (its rows can then be priced as they are).
    builder_priced: bool,
}

impl SqpScratch {
    /// The solution [`price_terms`] priced, stacked per axis (x over the horizon, then y, z).
    pub fn priced_solution(&self) -> &[f64] {
        &self.x
    }
}

/// Adds every term to the QP, each row tagged with its term's index.
fn add_terms(qp: &mut QpBuilder, terms: &[Box<dyn PlannerTerm>], ctx: &TermContext<'_>) {
    for (k, term) in terms.iter().enumerate() {
        qp.set_tag(k as u16);
        term.add_to(ctx, qp);
    }
}

/// The positions of a double integrator from `p`, `v` under `acc`, one per step.
fn roll_out(p: DVec3, v: DVec3, acc: &[DVec3], dt_s: f64, out: &mut Vec<DVec3>) {
    out.clear();
    let (mut p, mut v) = (p, v);
    for a in acc {
        p += v * dt_s;
        v += *a * dt_s;
        out.push(p);
    }
}

/// Solves the vehicle's QP, then the optional SQP refinement passes: re-linearise about the
/// new plan, solve again. A failed pass keeps the last solved one. Returns the outcome and
/// whether a refinement was accepted (then [`price_terms`] prices about its linearisation).
pub fn solve_with_sqp(
    solver: &mut PlannerSolver,
    terms: &[Box<dyn PlannerTerm>],
    ctx: &TermContext<'_>,
    params: &PlannerParams,
    scratch: &mut SqpScratch,
) -> (PlanOutcome, bool) {
    add_terms(solver.begin(ctx.position, ctx.velocity), terms, ctx);
    let mut outcome = solver.finish(params);
    let mut refined = false;
    scratch.builder_priced = true;
    for _ in 1..params.sqp_iterations {
        if !outcome.is_solved() {
            break;
        }
        let (p, v, dt) = (ctx.position, ctx.velocity, params.dt_s);
        roll_out(p, v, &solver.accelerations, dt, &mut scratch.candidate);
        let again = TermContext {
            linearization: &scratch.candidate,
            ..*ctx
        };
        add_terms(solver.begin(ctx.position, ctx.velocity), terms, &again);
        match solver.refine(params) {
            Some(o) => {
                outcome = o;
                refined = true;
                std::mem::swap(&mut scratch.relinearized, &mut scratch.candidate);
            }
            None => {
                // The builder holds the failed pass's rows, not the kept one's.
                scratch.builder_priced = false;
                break;
            }
        }
    }
    (outcome, refined)
}

/// Each term's cost at the accelerations the solver holds, into `last` (one per term),
/// linearised as the accepted pass was (`refined`, from [`solve_with_sqp`]). Call it right
/// after [`solve_with_sqp`] with the same solver and scratch: the scratch says whether the
/// solver's builder still holds the rows to price.
pub fn price_terms(
    terms: &[Box<dyn PlannerTerm>],
    ctx: &TermContext<'_>,
    refined: bool,
    solver: &PlannerSolver,
    params: &PlannerParams,
    scratch: &mut SqpScratch,
    last: &mut Vec<f64>,
) {
    let SqpScratch {
        pricing,
        x,
        relinearized,
        builder_priced,
        ..
    } = scratch;
    let ctx = TermContext {
        linearization: if refined {
            relinearized
        } else {
            ctx.linearization
        },
        ..*ctx
    };
    let pred = solver.builder().prediction();
    if pricing.first().is_some_and(|b| b.prediction() != pred) {
        pricing.clear();
    }
    pricing.resize_with(terms.len(), || QpBuilder::new(pred.clone()));
    let n = params.horizon;
    x.clear();
    x.resize(3 * n, 0.0);
    for (m, a) in solver.accelerations.iter().enumerate().take(n) {
        for axis in 0..3 {
            x[axis * n + m] = a[axis];
        }
    }
    // Inside the acceleration box (the planner clamps every plan to it) the rows that hold
    // for every acceleration in the box add nothing to a term's value, and most avoidance
    // rows of a swarm are such rows: they are not built (same values to the bit).
    let a_max = params.max_accel_mps2;
    let in_box = x.iter().all(|v| v.abs() <= a_max);
    // The solver's builder holds every term's rows, built about this linearisation with the
    // same rows left out (and more pruned, which hold in the box): only the costs are built
    // again, each term's rows are priced where they are.
    let reuse = *builder_priced && in_box;
    last.clear();
    for (k, (term, pricing)) in terms.iter().zip(pricing.iter_mut()).enumerate() {
        match (in_box, pricing.skips_redundant_rows()) {
            (true, Some(b)) if b == a_max => {}
            (true, _) => pricing.skip_redundant_rows(a_max),
            (false, _) => pricing.keep_every_row(),
        }
        pricing.costs_only(reuse);
        pricing.reset(ctx.position, ctx.velocity);
        term.add_to(&ctx, pricing);
        last.push(match reuse {
            true => pricing.value_with_rows_of(solver.builder(), k as u16, x, params.slack_weight),
            false => pricing.value(x, params.slack_weight),
        });
    }
}
