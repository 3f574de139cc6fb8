//! The io layer: files and messages in, base types out (may import `base`).
//!
//! | module | holds |
//! | --- | --- |
//! | [`mcapread`] | MCAP messages with chunk CRCs checked and a record size cap |
//! | [`rosmsg`] | ROS 1 / ROS 2 messages decoded from the schema in the log (`ros1msg`, `ros2msg`) |
//! | [`ros2`] | ROS 2 messages (CDR) we write: images, camera info, TF, gaze |
//! | [`log`] | MCAP robot logs -> depth frames with camera and `base_from_camera`; glasses logs; TF |
//! | [`pcd`] | PCL's PCD files (ascii, binary, binary_compressed) to point clouds |
//! | [`pupil`] | Pupil Cloud exports (`gaze.csv`, `fixations.csv`, `scene_camera.json`, ...) |
//! | [`neon`] | native Neon / Pupil Invisible recordings (`gaze ps1.raw`, `.dtype`, `calibration.bin`) |

pub mod log;
pub mod mcapread;
pub mod neon;
pub mod pcd;
pub mod pupil;
pub mod ros2;
pub mod rosmsg;
