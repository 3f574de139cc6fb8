//! ROS 2 over Zenoh without a ROS install: `gazepick live` (the node) and `gazepick play` (a log
//! published as a robot would), on rmw_zenoh's keys ([`rmw`]).

pub mod estimator;
pub mod msgs;
pub mod node;
pub mod play;
pub mod rmw;
pub mod session;
