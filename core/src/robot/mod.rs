//! The robot layer: one RGB-D frame to the objects on the table, their superquadrics, masks and
//! crops (may import `base`).
//!
//! | module | step |
//! | --- | --- |
//! | [`plane`] | RANSAC table plane with least-squares refinement and an oriented normal |
//! | [`cluster`] | Euclidean clustering of the points above the table, on the plane's 2D coordinates |
//! | [`hull`] | convex hulls, minimum-area rectangles and the paper's hull extrusion |
//! | [`superquadric`] | the superquadric: inside-outside function, surface sampling, surface distance |
//! | [`fit`] | Levenberg-Marquardt superquadric fit with free-space constraints |
//! | [`probes`] | the free-space probes: points the camera saw through, from the rays of one frame |
//! | `membership` | full-resolution cluster membership through a grid over the table plane |
//! | [`stacks`] | a cluster of objects standing on each other split at the support surface between them, seen or hidden by an overhang |
//! | `segment` | one view cut into parts: decimated points, table outline, cluster boxes, stack parts |
//! | [`estimate`] | the whole stage: cloud -> plane -> objects -> superquadrics |
//! | [`fusion`] | a moving robot's views in one frame: objects tracked across views and refitted on all of them |
//! | [`project`] | superquadrics seen by the robot camera: boxes, silhouettes, depth order, masked crops |
//! | [`background`] | the table's colours learnt from the segmentation, to mask glasses crops |
//! | [`realism`] | how a depth frame fails: valid fraction, gaps beside depth steps by side, plane noise by range, flying pixels (real against simulated sensors) |
//! | [`synthetic`] | tabletops of superquadrics rendered to clouds in code (tests, examples, the demo) |

pub mod background;
pub mod cluster;
pub mod estimate;
pub mod fit;
pub mod fusion;
pub mod hull;
mod membership;
pub mod plane;
pub mod probes;
pub mod project;
pub mod realism;
pub(crate) mod segment;
pub mod stacks;
pub mod superquadric;
pub mod synthetic;
