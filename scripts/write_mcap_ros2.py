#!/usr/bin/env python3
"""Write a small robot log with the Python `mcap-ros2-support` package (not our writer), so the
Rust reader is tested on a file made by other code: Tiago topic names, a 16UC1 depth image, an rgb8
image, camera info with plumb_bob distortion, /tf_static and a moving /tf. Prints the values it
wrote as JSON for the test to compare with.

    python3 scripts/write_mcap_ros2.py out.mcap
"""
import json
import math
import sys

from mcap_ros2.writer import Writer

SEP = "=" * 80 + "\n"
TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n"
IMAGE = ("std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\n"
         "uint32 step\nuint8[] data\n" + SEP + HEADER + SEP + TIME)
INFO = ("std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\n"
        "float64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\n"
        "sensor_msgs/RegionOfInterest roi\n" + SEP + HEADER + SEP + TIME + SEP +
        "MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n")
TF = ("geometry_msgs/TransformStamped[] transforms\n" + SEP +
      "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n" +
      SEP + HEADER + SEP + TIME + SEP +
      "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n" + SEP +
      "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n" + SEP +
      "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n")

W, H = 8, 6
STAMP = 7_250_000_000


def header(t, frame):
    return {"stamp": {"sec": t // 1_000_000_000, "nanosec": t % 1_000_000_000}, "frame_id": frame}


def tf(t, parent, child, xyz, q):
    return {"header": header(t, parent), "child_frame_id": child,
            "transform": {"translation": dict(zip("xyz", xyz)), "rotation": dict(zip("xyzw", q))}}


def main(path):
    depth = [500 + 10 * i for i in range(W * H)]
    rgb = [(7 * i) % 256 for i in range(W * H * 3)]
    k = [525.0, 0.0, 3.5, 0.0, 524.0, 2.5, 0.0, 0.0, 1.0]
    d = [0.01, -0.02, 0.0, 0.0, 0.001]
    # The head pitches down 0.3 rad about y and moves 2 cm in x between two /tf stamps.
    s, c = math.sin(0.15), math.cos(0.15)
    with open(path, "wb") as f:
        w = Writer(f)
        img = w.register_msgdef("sensor_msgs/msg/Image", IMAGE)
        info = w.register_msgdef("sensor_msgs/msg/CameraInfo", INFO)
        tfs = w.register_msgdef("tf2_msgs/msg/TFMessage", TF)
        opt = "xtion_rgb_optical_frame"
        w.write_message("/tf_static", tfs, {"transforms": [tf(0, "xtion_rgb_frame", opt, [0, 0, 0], [-0.5, 0.5, -0.5, 0.5])]}, 0, 0)
        w.write_message("/tf", tfs, {"transforms": [tf(STAMP - 50_000_000, "base_link", "xtion_rgb_frame", [0.10, 0.0, 1.2], [0.0, s, 0.0, c])]},
                        STAMP - 50_000_000, STAMP - 50_000_000)
        w.write_message("/xtion/depth_registered/camera_info", info,
                        {"header": header(STAMP, opt), "height": H, "width": W, "distortion_model": "plumb_bob", "d": d, "k": k,
                         "r": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0], "p": [525.0, 0, 3.5, 0, 0, 524.0, 2.5, 0, 0, 0, 1.0, 0],
                         "binning_x": 0, "binning_y": 0,
                         "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}}, STAMP, STAMP)
        w.write_message("/xtion/depth_registered/image_raw", img,
                        {"header": header(STAMP, opt), "height": H, "width": W, "encoding": "16UC1", "is_bigendian": 0,
                         "step": 2 * W, "data": b"".join(v.to_bytes(2, "little") for v in depth)}, STAMP, STAMP)
        w.write_message("/xtion/rgb/image_raw", img,
                        {"header": header(STAMP, opt), "height": H, "width": W, "encoding": "rgb8", "is_bigendian": 0,
                         "step": 3 * W, "data": bytes(rgb)}, STAMP, STAMP)
        w.write_message("/tf", tfs, {"transforms": [tf(STAMP + 50_000_000, "base_link", "xtion_rgb_frame", [0.12, 0.0, 1.2], [0.0, s, 0.0, c])]},
                        STAMP + 50_000_000, STAMP + 50_000_000)
        w.finish()
    json.dump({"stamp_ns": STAMP, "width": W, "height": H, "depth_mm": depth, "rgb": rgb, "k": k, "d": d,
               "base_from_body": {"translation": [0.11, 0.0, 1.2], "rotation_xyzw": [0.0, s, 0.0, c]},
               "body_from_optical": [-0.5, 0.5, -0.5, 0.5]}, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1])
