"""A node's settings as ROS 2 parameters, read by an independent DDS (Cyclone DDS, Python)
through the rcl_interfaces services the way `ros2 param list|get|set` calls them: requests on
`rq/<node>/<service>Request`, replies on `rr/<node>/<service>Reply` (ros2-client serves the
"enhanced" mapping: plain request and reply payloads, matched by sample identity — as
rmw_fastrtps, Jazzy's default RMW, sends them). One client, so every reply is ours.

usage: params_peer.py DOMAIN NODE NAME=VALUE...   (VALUE as Python literal: 10, 'x', [1.0])
  list_parameters names every NAME; get_parameters returns each VALUE with its ROS type;
  set_parameters is refused, with a reason (the settings are read-only).
"""
import ast
import sys
import time
from dataclasses import dataclass

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import float64, int64, sequence, uint8, uint64
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from ros_types import check, passed


@dataclass
class ListParameters_Request(IdlStruct, typename="rcl_interfaces::srv::dds_::ListParameters_Request_"):
    prefixes: sequence[str]
    depth: uint64


@dataclass
class ListParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::ListParametersResult_"):
    names: sequence[str]
    prefixes: sequence[str]


@dataclass
class ListParameters_Response(IdlStruct, typename="rcl_interfaces::srv::dds_::ListParameters_Response_"):
    result: ListParametersResult


@dataclass
class ParameterValue(IdlStruct, typename="rcl_interfaces::msg::dds_::ParameterValue_"):
    type: uint8
    bool_value: bool
    integer_value: int64
    double_value: float64
    string_value: str
    byte_array_value: sequence[uint8]
    bool_array_value: sequence[bool]
    integer_array_value: sequence[int64]
    double_array_value: sequence[float64]
    string_array_value: sequence[str]


@dataclass
class GetParameters_Request(IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Request_"):
    names: sequence[str]


@dataclass
class GetParameters_Response(IdlStruct, typename="rcl_interfaces::srv::dds_::GetParameters_Response_"):
    values: sequence[ParameterValue]


@dataclass
class Parameter(IdlStruct, typename="rcl_interfaces::msg::dds_::Parameter_"):
    name: str
    value: ParameterValue


@dataclass
class SetParameters_Request(IdlStruct, typename="rcl_interfaces::srv::dds_::SetParameters_Request_"):
    parameters: sequence[Parameter]


@dataclass
class SetParametersResult(IdlStruct, typename="rcl_interfaces::msg::dds_::SetParametersResult_"):
    successful: bool
    reason: str


@dataclass
class SetParameters_Response(IdlStruct, typename="rcl_interfaces::srv::dds_::SetParameters_Response_"):
    results: sequence[SetParametersResult]


# rcl_interfaces/msg/ParameterType
TYPES = {1: "bool_value", 2: "integer_value", 3: "double_value", 4: "string_value",
         6: "bool_array_value", 7: "integer_array_value", 8: "double_array_value", 9: "string_array_value"}

QOS = Qos(Policy.Reliability.Reliable(duration(milliseconds=100)), Policy.Durability.Volatile,
          Policy.History.KeepLast(10))


def call(dp, node, service, req_type, resp_type, request, timeout=30):
    """Sends `request` until a reply comes (the server's reader may not be matched yet)."""
    w = DataWriter(dp, Topic(dp, f"rq/{node}/{service}Request", req_type), qos=QOS)
    r = DataReader(dp, Topic(dp, f"rr/{node}/{service}Reply", resp_type), qos=QOS)
    end = time.time() + timeout
    while time.time() < end:
        w.write(request)
        t = time.time()
        while time.time() - t < 1.0:
            got = [m for m in r.take(N=10) if isinstance(m, resp_type)]
            if got:
                return got[0]
            time.sleep(0.02)
    return None


def plain(v):
    field = TYPES.get(v.type)
    got = getattr(v, field) if field else None
    return list(got) if isinstance(got, (list, tuple)) or field and field.endswith("array_value") else got


def main():
    domain, node = int(sys.argv[1]), sys.argv[2].strip("/")
    want = dict(a.split("=", 1) for a in sys.argv[3:])
    want = {k: ast.literal_eval(v) for k, v in want.items()}
    dp = DomainParticipant(domain)
    listed = call(dp, node, "list_parameters", ListParameters_Request, ListParameters_Response,
                  ListParameters_Request(prefixes=[], depth=0))
    check(listed is not None, f"/{node}/list_parameters answered")
    names = list(listed.result.names)
    check(all(k in names for k in want), f"/{node} lists its settings as parameters ({len(names)}: {', '.join(sorted(names))})")
    got = call(dp, node, "get_parameters", GetParameters_Request, GetParameters_Response,
               GetParameters_Request(names=list(want)))
    check(got is not None and len(got.values) == len(want), f"/{node}/get_parameters answered for {len(want)} names")
    values = {k: plain(v) for k, v in zip(want, got.values)}
    check(values == want, f"/{node}'s parameters hold the node's settings, typed ({values})")
    name = next(iter(want))
    v = got.values[0]
    # Another value than the node's (a set to the same value changes nothing and is allowed).
    v.integer_value += 1
    v.double_value += 1.0
    v.string_value += "x"
    v.string_array_value = list(v.string_array_value) + ["x"]
    res = call(dp, node, "set_parameters", SetParameters_Request, SetParameters_Response,
               SetParameters_Request(parameters=[Parameter(name=name, value=v)]))
    check(res is not None and len(res.results) == 1 and not res.results[0].successful and "read-only" in res.results[0].reason,
          f"set_parameters on `{name}` is refused: {res.results[0].reason if res and res.results else None!r}")
    print(f"ros2 parameters: {passed()} checks passed", flush=True)


if __name__ == "__main__":
    main()
