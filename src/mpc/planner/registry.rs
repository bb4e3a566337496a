//! Planner terms by name: the scenario file's `[[planner.terms]]` list is turned into term
//! instances through factories that built-ins and plugins register under a name.

use std::collections::BTreeMap;

use super::PlannerTerm;
use super::terms::{
    AccelerationEffort, AltitudeBand, LeaderTracking, ObstacleAvoidance, SlotTracking,
    VehicleAvoidance,
};

/// The parameters of one `[[planner.terms]]` entry, with the key path for error messages.
/// Every key must be read: [`TermParams::finish`] rejects the ones no factory asked for.
pub struct TermParams<'a> {
    key: String,
    table: &'a toml::Table,
    used: Vec<&'static str>,
}

impl<'a> TermParams<'a> {
    /// Wraps entry `index` of the list.
    pub fn new(index: usize, table: &'a toml::Table) -> Self {
        Self {
            key: format!("planner.terms[{index}]"),
            table,
            used: vec!["name"],
        }
    }

    /// Key path of a parameter, e.g. `planner.terms[2].max_m`.
    pub fn path(&self, name: &str) -> String {
        format!("{}.{name}", self.key)
    }

    fn number(&mut self, name: &'static str) -> Result<Option<f64>, String> {
        self.used.push(name);
        match self.table.get(name) {
            None => Ok(None),
            Some(toml::Value::Float(v)) if v.is_finite() => Ok(Some(*v)),
            Some(toml::Value::Integer(v)) => Ok(Some(*v as f64)),
            Some(other) => Err(format!(
                "{} must be a finite number, got {other}",
                self.path(name)
            )),
        }
    }

    /// An optional number.
    pub fn f64_or(&mut self, name: &'static str, default: f64) -> Result<f64, String> {
        Ok(self.number(name)?.unwrap_or(default))
    }

    /// An optional number (`None` when absent).
    pub fn f64_opt(&mut self, name: &'static str) -> Result<Option<f64>, String> {
        self.number(name)
    }

    /// A required number.
    pub fn f64(&mut self, name: &'static str) -> Result<f64, String> {
        self.number(name)?
            .ok_or_else(|| format!("{} is required", self.path(name)))
    }

    /// Rejects a value outside `[min, max]`.
    pub fn check_range(
        &self,
        name: &'static str,
        v: f64,
        min: f64,
        max: f64,
    ) -> Result<f64, String> {
        if (min..=max).contains(&v) {
            Ok(v)
        } else {
            Err(format!(
                "{} must be between {min} and {max}, got {v}",
                self.path(name)
            ))
        }
    }

    /// Fails on keys that were never read.
    pub fn finish(self) -> Result<(), String> {
        match self.table.keys().find(|k| !self.used.contains(&k.as_str())) {
            Some(k) => Err(format!("{} is not a parameter of this term", self.path(k))),
            None => Ok(()),
        }
    }
}

/// Makes a term from its parameters, or says which parameter is wrong.
pub type TermFactory =
    Box<dyn Fn(&mut TermParams<'_>) -> Result<Box<dyn PlannerTerm>, String> + Send + Sync>;

/// Term factories by name.
pub struct TermRegistry {
    factories: BTreeMap<String, TermFactory>,
}

/// Names of the built-in terms, in the default order.
pub const DEFAULT_TERMS: [&str; 5] = [
    "leader_tracking",
    "slot_tracking",
    "acceleration_effort",
    "obstacle_avoidance",
    "vehicle_avoidance",
];

fn weight_only<T: PlannerTerm>(make: fn(Option<f64>) -> T) -> TermFactory {
    Box::new(move |p| {
        let w = p.f64_opt("weight")?;
        if let Some(w) = w {
            p.check_range("weight", w, 0.0, 1e9)?;
        }
        Ok(Box::new(make(w)) as Box<dyn PlannerTerm>)
    })
}

impl Default for TermRegistry {
    fn default() -> Self {
        let mut r = Self {
            factories: BTreeMap::new(),
        };
        r.register(
            "leader_tracking",
            weight_only(|weight| LeaderTracking { weight }),
        );
        r.register(
            "slot_tracking",
            weight_only(|weight| SlotTracking { weight }),
        );
        r.register(
            "acceleration_effort",
            weight_only(|weight| AccelerationEffort { weight }),
        );
        r.register(
            "obstacle_avoidance",
            weight_only(|weight| ObstacleAvoidance { weight }),
        );
        r.register(
            "vehicle_avoidance",
            weight_only(|weight| VehicleAvoidance { weight }),
        );
        r.register(
            "altitude_band",
            Box::new(|p| {
                let min_m = p.f64_or("min_m", f64::NEG_INFINITY)?;
                let max_m = p.f64_or("max_m", f64::INFINITY)?;
                if min_m >= max_m {
                    return Err(format!(
                        "{} must be below max_m ({max_m}), got {min_m}",
                        p.path("min_m")
                    ));
                }
                let weight = p.f64_or("weight", 1e4)?;
                p.check_range("weight", weight, 0.0, 1e9)?;
                Ok(Box::new(AltitudeBand {
                    min_m,
                    max_m,
                    weight,
                }))
            }),
        );
        r
    }
}

impl TermRegistry {
    /// Registers (or replaces) the factory for `name`.
    pub fn register(&mut self, name: impl Into<String>, factory: TermFactory) {
        self.factories.insert(name.into(), factory);
    }

    /// Registered names, sorted.
    pub fn names(&self) -> Vec<&str> {
        self.factories.keys().map(|k| k.as_str()).collect()
    }

    /// Builds the terms of a `[[planner.terms]]` list (or the default list when `None`).
    pub fn build(
        &self,
        specs: Option<&[toml::Table]>,
    ) -> Result<Vec<Box<dyn PlannerTerm>>, (String, String)> {
        let Some(specs) = specs else {
            let empty = toml::Table::new();
            return DEFAULT_TERMS
                .iter()
                .enumerate()
                .map(|(i, name)| {
                    (self.factories[*name])(&mut TermParams::new(i, &empty))
                        .map_err(|e| (format!("planner.terms[{i}]"), e))
                })
                .collect();
        };
        let mut out = Vec::with_capacity(specs.len());
        for (i, table) in specs.iter().enumerate() {
            let key = format!("planner.terms[{i}].name");
            let name = match table.get("name") {
                Some(toml::Value::String(s)) => s.as_str(),
                Some(other) => return Err((key, format!("must be a string, got {other}"))),
                None => return Err((key, "is required".into())),
            };
            let Some(factory) = self.factories.get(name) else {
                return Err((
                    key,
                    format!(
                        "names no registered term, got {name:?} (known: {})",
                        self.names().join(", ")
                    ),
                ));
            };
            let mut params = TermParams::new(i, table);
            let term = factory(&mut params).map_err(|e| (format!("planner.terms[{i}]"), e))?;
            params
                .finish()
                .map_err(|e| (format!("planner.terms[{i}]"), e))?;
            out.push(term);
        }
        Ok(out)
    }
}
