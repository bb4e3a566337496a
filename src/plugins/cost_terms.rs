//! Opening the planner's term list to users, in bevy idiom.

use bevy_app::prelude::*;

use crate::mpc::planner::{PlannerTerm, TermFactory};
use crate::resources::{ExtraPlannerTerms, PlannerTermRegistry};

/// Adds planner terms to an [`App`].
pub trait AppPlannerTermsExt {
    /// Appends a term instance to every vehicle's QP (after the scenario's terms, in
    /// registration order).
    fn add_planner_term(&mut self, term: impl PlannerTerm) -> &mut Self;
    /// Makes a term usable from scenario files as `[[planner.terms]] name = "<name>"`.
    fn register_planner_term(&mut self, name: &str, factory: TermFactory) -> &mut Self;
}

impl AppPlannerTermsExt for App {
    fn add_planner_term(&mut self, term: impl PlannerTerm) -> &mut Self {
        self.world_mut()
            .get_resource_or_init::<ExtraPlannerTerms>()
            .0
            .push(Box::new(term));
        self
    }

    fn register_planner_term(&mut self, name: &str, factory: TermFactory) -> &mut Self {
        self.world_mut()
            .get_resource_or_init::<PlannerTermRegistry>()
            .0
            .register(name, factory);
        self
    }
}

/// Ships one term instance as a plugin: `app.add_plugins(CostTermPlugin(MyTerm { .. }))`.
pub struct CostTermPlugin<T>(pub T);

impl<T: PlannerTerm + Clone> Plugin for CostTermPlugin<T> {
    fn build(&self, app: &mut App) {
        app.add_planner_term(self.0.clone());
    }

    fn is_unique(&self) -> bool {
        false
    }
}
