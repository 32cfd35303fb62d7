"""ROS 2 message types as DDS has them (`pkg::msg::dds_::Type_`), written from their ROS 2
definitions for Eclipse Cyclone DDS's Python binding (`cyclonedds`): what a ROS 2 node without
ROS needs to talk to vantage's topics. Shared by ros2_listener.py and ros2_camera.py."""

from dataclasses import dataclass

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float32, float64, int32, sequence, uint8, uint32, uint64


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class PointField(IdlStruct, typename="sensor_msgs::msg::dds_::PointField_"):
    name: str
    offset: uint32
    datatype: uint8
    count: uint32


@dataclass
class PointCloud2(IdlStruct, typename="sensor_msgs::msg::dds_::PointCloud2_"):
    header: Header
    height: uint32
    width: uint32
    fields: sequence[PointField]
    is_bigendian: bool
    point_step: uint32
    row_step: uint32
    data: sequence[uint8]
    is_dense: bool


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point
    orientation: Quaternion


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header
    pose: Pose


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3
    rotation: Quaternion


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header
    child_frame_id: str
    transform: Transform


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped]


@dataclass
class Stamp(IdlStruct, typename="vantage_msgs::msg::dds_::Stamp_"):
    seq: uint64
    stamp_ns: uint64
    publish_ns: uint64
    schema_version: uint32


@dataclass
class Command(IdlStruct, typename="vantage_msgs::msg::dds_::Command_"):
    stamp: Stamp
    kind: uint32
    theta: float32
    torso: float32
    expected_gain: float32
    cost: float32
    class_index: uint32
    class_name: str
    x: float32
    y: float32
    yaw: float32
    grasp_pose: Pose
    confidence: float32
    why: str


def dds_topic(name):
    """A ROS 2 topic's DDS name: /vantage/scan -> rt/vantage/scan."""
    return "rt/" + name.lstrip("/")
