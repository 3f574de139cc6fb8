//! What a layout is made of and why one is rejected: the objects as placed ([`Placed`], with the
//! object each stands on) and the rejection reasons ([`Reject`]). Shared by `layout` and
//! `stacks` (re-exported from `layout`).

use glam::{DQuat, DVec3};

/// An object standing on the table, or on another object.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Placed {
    /// Index in the catalog.
    pub catalog_index: usize,
    /// Catalog name.
    pub name: String,
    /// Centre of the superquadric, `base` frame, m.
    pub position_m: DVec3,
    /// `base_from_object` rotation.
    pub rotation: DQuat,
    /// Index (in the layout) of the object this one stands on; `None`: on the table.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub supported_by: Option<usize>,
}

/// Why a proposed layout was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Reject {
    /// No camera pose met the height, tilt and distance ranges together.
    Camera,
    /// An object found no free spot in the placement area.
    NoRoom,
    /// An object came to rest on another one.
    Stacked,
    /// An object tipped over.
    Tipped,
    /// An object left the table.
    OffTable,
    /// Two objects ended closer than the minimum gap.
    TooClose,
    /// An object was still moving when the simulation time ran out.
    Unsettled,
    /// An object's unoccluded silhouette touches the image border.
    OutOfFrame,
    /// An object is less visible than the spec allows (or more, for the upper bound).
    Visibility,
    /// Fewer occluded objects than the spec asks for.
    TooFewOccluded,
    /// A stack toppled: a carried object slid off its carrier or tipped.
    Toppled,
    /// Fewer stacks than the spec asks for.
    TooFewStacks,
}

impl Reject {
    /// Short name for reports.
    pub fn name(self) -> &'static str {
        match self {
            Reject::Camera => "camera",
            Reject::NoRoom => "no room",
            Reject::Stacked => "stacked",
            Reject::Tipped => "tipped",
            Reject::OffTable => "off table",
            Reject::TooClose => "too close",
            Reject::Unsettled => "unsettled",
            Reject::OutOfFrame => "out of frame",
            Reject::Visibility => "visibility",
            Reject::TooFewOccluded => "too few occluded",
            Reject::Toppled => "toppled",
            Reject::TooFewStacks => "too few stacks",
        }
    }
}

/// Tilt beyond which an object counts as tipped over, radians.
pub const TIPPED_RAD: f64 = 10.0 * std::f64::consts::PI / 180.0;
