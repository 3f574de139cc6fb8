//! The io layer: files and messages in, base types out (may import `base`).
//!
//! | module | holds |
//! | --- | --- |
//! | [`messages`] | messages from any container: MCAP, ROS 1 bag, rosbag2 `.db3` (told by the first bytes) |
//! | [`bag`] | ROS 1 bags (2.0; none / bz2 / lz4 chunks), streamed |
//! | [`db3`] | rosbag2 sqlite3 storage, streamed in timestamp order (native) |
//! | [`mcapread`] | MCAP messages with chunk CRCs checked and a record size cap |
//! | [`rosmsg`] | ROS 1 / ROS 2 messages decoded from the schema in the log (`ros1msg`, `ros2msg`) |
//! | [`ros2`] | ROS 2 messages (CDR) we write: images, camera info, TF, gaze |
//! | [`log`] | MCAP robot logs -> depth frames with camera and `base_from_camera`; glasses logs; TF |
//! | [`pcd`] | PCL's PCD files (ascii, binary, binary_compressed) to point clouds |
//! | [`pupil`] | Pupil Cloud exports (`gaze.csv`, `fixations.csv`, `scene_camera.json`, ...) |
//! | [`neon`] | native Neon / Pupil Invisible recordings (`gaze ps1.raw`, `.dtype`, `calibration.bin`) |

pub mod bag;
#[cfg(feature = "native")]
pub mod db3;
pub mod log;
pub mod mcapread;
pub mod messages;
pub mod neon;
pub mod pcd;
pub mod pupil;
pub mod ros2;
pub mod rosmsg;
