//! Stacks: objects standing on objects (`[stacks]` in a spec). A carried object is placed on its
//! carrier's top before the drop; rapier settles the stack, and [`check_stacks`] rejects a stack
//! that toppled (the carried object slid off, tipped or came to rest elsewhere).
//!
//! A spec without `[stacks]` (probability 0) draws nothing from the seed's stream, so every
//! existing scene keeps its layout bit for bit.

use glam::{DQuat, DVec2, DVec3};
use serde::Deserialize;

use crate::catalog::Catalog;
use crate::error::{Error, Result};
use crate::placed::{Placed, Reject, TIPPED_RAD};
use gazepick_core::base::rng::SplitMix64;

/// Most levels of a stack (the table's object is level 1).
pub const MAX_LEVELS: u32 = 3;

/// How far (m) a carried object's bottom may end from its carrier's top, and still rest on it.
pub const REST_TOLERANCE_M: f64 = 0.006;

/// `[stacks]`: which objects may stand on which, and how often.
#[derive(Debug, Clone, Deserialize, serde::Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct StacksSpec {
    /// Chance that an object allowed to be carried is placed on an object already placed that may
    /// carry it (rather than on the table). 0: no stacks, and nothing drawn for them.
    pub probability: f64,
    /// Names that may carry another object (their top must be flat); empty: every object.
    pub carriers: Vec<String>,
    /// Names that may stand on another object; empty: every object.
    pub carried: Vec<String>,
    /// Levels at most, 1..=3 (1: nothing is carried).
    pub max_levels: u32,
    /// At least this many stacks (carried objects) per scene; layouts with fewer are rejected
    /// ([`Reject::TooFewStacks`]).
    pub min_stacks: usize,
}

impl Default for StacksSpec {
    fn default() -> Self {
        Self { probability: 0.0, carriers: Vec::new(), carried: Vec::new(), max_levels: 2, min_stacks: 0 }
    }
}

impl StacksSpec {
    /// Whether layouts draw stacks at all.
    pub fn enabled(&self) -> bool {
        self.probability > 0.0 && self.max_levels > 1
    }

    /// Range checks; `bad(key, message)` builds the error naming the field.
    pub fn check(&self, bad: &dyn Fn(&str, String) -> Error, count: usize) -> Result<()> {
        if !(0.0..=1.0).contains(&self.probability) {
            return Err(bad("probability", format!("{} must be in [0, 1]", self.probability)));
        }
        if !(1..=MAX_LEVELS).contains(&self.max_levels) {
            return Err(bad("max_levels", format!("{} must be in 1..={MAX_LEVELS}", self.max_levels)));
        }
        // Each object on the table heads a tower of at most `max_levels`: the rest can be carried.
        let most = count - count.div_ceil(self.max_levels.max(1) as usize);
        if self.min_stacks > most || (self.min_stacks > 0 && !self.enabled()) {
            return Err(bad(
                "min_stacks",
                format!(
                    "{} stacks cannot be made of {count} objects with probability {} and max_levels {}",
                    self.min_stacks, self.probability, self.max_levels
                ),
            ));
        }
        Ok(())
    }
}

/// Which catalog objects may carry and be carried, resolved against the catalog.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct StackRoles {
    /// Per catalog index: may carry.
    pub carrier: Vec<bool>,
    /// Per catalog index: may be carried.
    pub carried: Vec<bool>,
}

impl StackRoles {
    /// Resolve the spec's names (`file` names the spec in errors).
    pub fn resolve(spec: &StacksSpec, catalog: &Catalog, file: &str) -> Result<Self> {
        if let Some(n) = spec.carriers.iter().chain(&spec.carried).find(|n| catalog.index_of(n).is_none()) {
            return Err(Error::UnknownObject { file: file.to_string(), name: n.clone(), known: catalog.names() });
        }
        Ok(Self::known(spec, catalog))
    }

    /// The roles of the names the catalog knows (the others ignored: [`StackRoles::resolve`]
    /// reports them).
    pub fn known(spec: &StacksSpec, catalog: &Catalog) -> Self {
        let flags = |names: &[String]| -> Vec<bool> {
            let mut out = vec![names.is_empty(); catalog.objects.len()];
            for i in names.iter().filter_map(|n| catalog.index_of(n)) {
                out[i] = true;
            }
            out
        };
        Self { carrier: flags(&spec.carriers), carried: flags(&spec.carried) }
    }
}

/// Level of object `k` in its stack (1: on the table), following `supported_by`.
pub fn level(objects: &[Placed], k: usize) -> u32 {
    let mut level = 1;
    let mut at = k;
    while let Some(below) = objects.get(at).and_then(|p| p.supported_by) {
        level += 1;
        at = below;
        if level > MAX_LEVELS + 1 {
            break;
        }
    }
    level
}

/// The carrier for an object of catalog index `ci` about to be placed, drawn from the placed
/// objects that may carry it (their role, a free top, a level below the spec's), or `None`: the
/// object goes on the table. Draws from `rng` only when the spec has stacks.
pub fn draw_carrier(
    spec: &StacksSpec,
    roles: &StackRoles,
    placed: &[Placed],
    ci: usize,
    rng: &mut SplitMix64,
) -> Option<usize> {
    if !spec.enabled() || !roles.carried.get(ci).copied().unwrap_or(false) {
        return None;
    }
    let free: Vec<usize> = (0..placed.len())
        .filter(|&k| {
            roles.carrier.get(placed[k].catalog_index).copied().unwrap_or(false)
                && !placed.iter().any(|p| p.supported_by == Some(k))
                && level(placed, k) < spec.max_levels
        })
        .collect();
    let roll = rng.next_f64();
    if free.is_empty() || roll >= spec.probability {
        return None;
    }
    free.get(rng.below(free.len())).copied()
}

/// Object `ci` placed on `carrier` (index `k` in the layout): centre over a point of the
/// carrier's top drawn so that the carried object's centre of mass stays over the top face
/// (rapier decides whether it stays), any yaw, 1 mm above the top.
pub fn place_on(catalog: &Catalog, carrier: &Placed, k: usize, ci: usize, rng: &mut SplitMix64) -> Option<Placed> {
    let below = catalog.objects.get(carrier.catalog_index)?;
    let above = catalog.objects.get(ci)?;
    // The flat part of the top: a superquadric's cross-section exponent rounds its corners; half
    // the semi-axes is inside the top of every catalog shape.
    let reach = DVec2::new(below.size_m[0], below.size_m[1]) * 0.5;
    let offset = carrier.rotation * DVec3::new(rng.uniform(-reach.x, reach.x), rng.uniform(-reach.y, reach.y), 0.0);
    let yaw = rng.uniform(0.0, 2.0 * std::f64::consts::PI);
    let top_m = carrier.position_m.z + below.size_m[2];
    Some(Placed {
        catalog_index: ci,
        name: above.name.clone(),
        position_m: DVec3::new(
            carrier.position_m.x + offset.x,
            carrier.position_m.y + offset.y,
            top_m + above.size_m[2] + 0.001,
        ),
        rotation: DQuat::from_xyzw(0.0, 0.0, libm::sin(0.5 * yaw), libm::cos(0.5 * yaw)),
        supported_by: Some(k),
    })
}

/// After the drop: every carried object rests upright on its carrier's top, inside its
/// footprint ([`Reject::Toppled`] otherwise), and the scene has the stacks the spec asks for.
pub fn check_stacks(objects: &[Placed], spec: &StacksSpec, catalog: &Catalog) -> std::result::Result<(), Reject> {
    let mut stacks = 0;
    for p in objects {
        let Some(k) = p.supported_by else { continue };
        stacks += 1;
        let (Some(carrier), Some(def), Some(cdef)) =
            (objects.get(k), catalog.objects.get(p.catalog_index), catalog.objects.get(objects[k].catalog_index))
        else {
            return Err(Reject::Toppled);
        };
        let up = |q: DQuat| libm::acos((q * DVec3::Z).z.clamp(-1.0, 1.0));
        if up(p.rotation) > TIPPED_RAD || up(carrier.rotation) > TIPPED_RAD {
            return Err(Reject::Toppled);
        }
        let bottom = p.position_m.z - def.size_m[2];
        let top = carrier.position_m.z + cdef.size_m[2];
        let local = carrier.rotation.inverse() * (p.position_m - carrier.position_m);
        let inside = local.x.abs() <= cdef.size_m[0] && local.y.abs() <= cdef.size_m[1];
        if (bottom - top).abs() > REST_TOLERANCE_M || !inside {
            return Err(Reject::Toppled);
        }
    }
    if stacks < spec.min_stacks {
        return Err(Reject::TooFewStacks);
    }
    Ok(())
}
