#!/usr/bin/env python3
"""A ROS 2 camera driver stand-in on Eclipse Cyclone DDS, through the vendor's
own Python binding (`pip install cyclonedds`), for the camera client's tests.
It publishes `sensor_msgs/msg/Image` on TOPIC and `sensor_msgs/msg/
CompressedImage` on TOPIC/compressed the way a camera driver with
image_transport's compressed plugin, on a robot running rmw_cyclonedds_cpp,
appears on the wire. It shares no code with the client; it follows the same
conventions as `jtc_cyclonedds.py` and `gripper_cyclonedds.py`.

    camera_cyclonedds.py DOMAIN TOPIC [--width 320] [--height 240] [--fps 15]
        [--format jpeg|png] [--raw-only | --compressed-only]
        [--stamp-offset-s S]

TOPIC is the ROS 2 topic, e.g. `/camera/color/image_raw`. Run it on loopback
only, e.g. CYCLONEDDS_URI='<CycloneDDS><Domain><General><Interfaces>
<NetworkInterface address="127.0.0.1"/></Interfaces></General></Domain>
</CycloneDDS>'.

Standard output, one line each, flushed:

    ready          once its writers exist (then it publishes at --fps)
    ok pause       after a `pause` line on stdin: it publishes nothing more
                   (a stalled camera; the writers stay, so do the matches)
    ok resume      after `resume`: frames flow again
    ok quit        after `quit`: it exits 0 (end of file on stdin: the same,
                   silently; SIGTERM and SIGINT too)
    error unknown command: LINE      for anything else

Sources, each fact from public material:

* Messages, from the interface files (ros2/common_interfaces):
  sensor_msgs/msg/Image.msg: `std_msgs/Header header, uint32 height, uint32
  width, string encoding, uint8 is_bigendian, uint32 step, uint8[] data`
  (step: "full row length in bytes"; data size step * rows);
  sensor_msgs/msg/CompressedImage.msg: `std_msgs/Header header, string
  format, uint8[] data`; std_msgs/msg/Header.msg: `builtin_interfaces/Time
  stamp, string frame_id`; builtin_interfaces/msg/Time.msg: `int32 sec,
  uint32 nanosec`. Encodings from sensor_msgs/image_encodings.hpp: `rgb8`,
  three 8-bit channels, red first.
* image_transport (ros-perception/image_common): a plugin's topic is the
  base topic plus `/` and the transport's name, here `TOPIC/compressed`.
  compressed_image_transport's CompressedPublisher (image_transport_plugins,
  compressed_publisher.cpp): `format` is the source image's encoding, then
  `; jpeg compressed ` or `; png compressed `, then the target format, `bgr8`
  for an 8-bit colour image, which it converts to with cv_bridge before
  cv::imencode(".jpg" / ".png"), so the JPEG / PNG holds BGR data as OpenCV
  writes it (a decoder gives back the source's colours). Its parameters'
  defaults: jpeg_quality 95, png_level 3.
* On the wire (rmw_cyclonedds_cpp, as in `jtc_cyclonedds.py`): DDS type
  names `<pkg>::msg::dds_::<Name>_`, topics `rt/<name>` (the name without its
  leading `/`), XCDR1 (CDR v0) encoding, unkeyed types. QoS: rclcpp's
  SensorDataQoS / rmw_qos_profile_sensor_data, best effort, volatile, keep
  last (depth 5 there; this stand-in keeps 1, as the brief for these tests
  asks; a best-effort reader matches either).
* Stamps: camera drivers stamp header.stamp with the capture time on the
  node's clock (the system clock, ROS time without sim time), frame_id the
  optical frame, e.g. realsense-ros' `camera_color_optical_frame`.

Choices where the sources are silent:

* The picture is the same every frame: left half (columns < width // 2) pure
  red (255, 0, 0), right half pure blue (0, 0, 255) in RGB, so a subscriber
  can check decoding and channel order. Raw: encoding `rgb8`, is_bigendian 0,
  step width * 3. Compressed: `rgb8; jpeg compressed bgr8` (default) or
  `rgb8; png compressed bgr8`, encoded once at start with cv2.imencode from
  the BGR copy of the picture (JPEG quality 95, PNG level 3).
* Frames go out on a fixed schedule at --fps; each frame's raw image and
  compressed image carry the same stamp, the wall clock when the frame is
  taken plus --stamp-offset-s (a camera machine whose clock runs S seconds
  ahead; negative: behind). frame_id `camera_color_optical_frame`.
* --raw-only / --compressed-only: only that writer is created.
* Unlike a real ROS 2 node it announces no node (no ros_discovery_info, no
  rosout, no parameter services): just the two writers.
"""

import argparse
import math
import signal
import sys
import threading
import time
from dataclasses import dataclass, field

import cv2
import numpy as np
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import int32, sequence, uint8, uint32
from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic

FRAME_ID = "camera_color_optical_frame"


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class Image(IdlStruct, typename="sensor_msgs::msg::dds_::Image_"):
    header: Header = field(default_factory=Header)
    height: uint32 = 0
    width: uint32 = 0
    encoding: str = ""
    is_bigendian: uint8 = 0
    step: uint32 = 0
    data: sequence[uint8] = field(default_factory=list)


@dataclass
class CompressedImage(IdlStruct, typename="sensor_msgs::msg::dds_::CompressedImage_"):
    header: Header = field(default_factory=Header)
    format: str = ""
    data: sequence[uint8] = field(default_factory=list)


def fast_data(cls):
    """Serialises `cls.data` (uint8[]) with the binding's own BytesMachine,
    a uint32 count and then the bytes, as the binding's sequence machine
    writes them, but in one copy instead of one struct argument per byte
    (a 640x480 rgb8 frame takes ~70 ms the binding's default way). The type
    and its XTypes type information stay `sequence<uint8>`. Left as it is if
    the binding's internals differ from what this expects."""
    try:
        from cyclonedds.idl._machinery import BytesMachine, PlainCdrV2SequenceOfPrimitiveMachine

        cls.__idl__.populate()
        for machine in (cls.__idl__.v1_machine, cls.__idl__.v2_machine):
            members = machine.members_machines
            if isinstance(members.get("data"), PlainCdrV2SequenceOfPrimitiveMachine):
                members["data"] = BytesMachine()
    except Exception:  # noqa: BLE001 - the slow way still works
        pass
    return cls


_out_lock = threading.Lock()


def say(line):
    """One line on standard output, flushed; quiet if the reader is gone."""
    with _out_lock:
        try:
            sys.stdout.write(line + "\n")
            sys.stdout.flush()
        except (BrokenPipeError, OSError, ValueError):
            pass


def picture(width, height):
    """The frame, RGB: left half red, right half blue."""
    rgb = np.zeros((height, width, 3), np.uint8)
    rgb[:, : width // 2] = (255, 0, 0)
    rgb[:, width // 2 :] = (0, 0, 255)
    return rgb


def compress(rgb, fmt):
    """(format string, bytes) as compressed_image_transport writes them."""
    bgr = np.ascontiguousarray(rgb[:, :, ::-1])  # cv_bridge's rgb8 -> bgr8
    if fmt == "jpeg":
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, 95])
    else:
        ok, buf = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, 3])
    if not ok:
        raise SystemExit(f"camera_cyclonedds: cv2.imencode failed for {fmt}")
    return f"rgb8; {fmt} compressed bgr8", buf.tobytes()


def stamp(t):
    sec = math.floor(t)
    nanosec = min(int(round((t - sec) * 1e9)), 999_999_999)
    return Time(sec=sec, nanosec=nanosec)


def arguments():
    p = argparse.ArgumentParser(description="A ROS 2 camera driver stand-in on Cyclone DDS.")
    p.add_argument("domain", type=int)
    p.add_argument("topic", help="the ROS 2 image topic, e.g. /camera/color/image_raw")
    p.add_argument("--width", type=int, default=320)
    p.add_argument("--height", type=int, default=240)
    p.add_argument("--fps", type=float, default=15.0)
    p.add_argument("--format", choices=("jpeg", "png"), default="jpeg")
    only = p.add_mutually_exclusive_group()
    only.add_argument("--raw-only", action="store_true", help="publish only TOPIC (sensor_msgs/Image)")
    only.add_argument("--compressed-only", action="store_true", help="publish only TOPIC/compressed")
    p.add_argument("--stamp-offset-s", type=float, default=0.0, help="added to every header.stamp")
    a = p.parse_args()
    if a.width <= 0 or a.height <= 0 or a.fps <= 0:
        p.error("--width, --height and --fps must be positive")
    if not a.topic.strip("/"):
        p.error("TOPIC must name a topic")
    return a


def main():
    a = arguments()
    fast_data(Image)
    fast_data(CompressedImage)
    dp = DomainParticipant(a.domain)
    cdr = Policy.DataRepresentation(use_cdrv0_representation=True)
    sensor_qos = Qos(Policy.Reliability.BestEffort, Policy.Durability.Volatile, Policy.History.KeepLast(1), cdr)
    base = a.topic.strip("/")

    def writer(topic, ty):
        return DataWriter(dp, Topic(dp, topic, ty, qos=sensor_qos), qos=sensor_qos)

    raw_writer = None if a.compressed_only else writer(f"rt/{base}", Image)
    compressed_writer = None if a.raw_only else writer(f"rt/{base}/compressed", CompressedImage)

    rgb = picture(a.width, a.height)
    raw = rgb.tobytes()
    fmt, jpeg = compress(rgb, a.format)

    paused = threading.Event()
    done = threading.Event()

    def commands():
        try:
            for line in sys.stdin:
                cmd = line.strip()
                if not cmd:
                    continue
                if cmd == "pause":
                    paused.set()
                elif cmd == "resume":
                    paused.clear()
                elif cmd == "quit":
                    say("ok quit")
                    break
                else:
                    say(f"error unknown command: {cmd}")
                    continue
                say(f"ok {cmd}")
        except (OSError, ValueError):
            pass
        done.set()

    def on_signal(*_):
        done.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    say("ready")
    threading.Thread(target=commands, name="stdin", daemon=True).start()

    period = 1.0 / a.fps
    next_t = time.monotonic()
    while not done.is_set():
        now = time.monotonic()
        if now < next_t:
            done.wait(next_t - now)
            continue
        next_t += period
        if next_t < now:  # fell behind (slow serialisation): no burst to catch up
            next_t = now + period
        if paused.is_set():
            continue
        header = Header(stamp=stamp(time.time() + a.stamp_offset_s), frame_id=FRAME_ID)
        if raw_writer is not None:
            raw_writer.write(
                Image(
                    header=header, height=a.height, width=a.width, encoding="rgb8",
                    is_bigendian=0, step=a.width * 3, data=raw,
                )
            )
        if compressed_writer is not None:
            compressed_writer.write(CompressedImage(header=header, format=fmt, data=jpeg))


if __name__ == "__main__":
    main()
