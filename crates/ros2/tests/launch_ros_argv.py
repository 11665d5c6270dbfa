"""The command lines a stock `ros2 launch` runs for the <node> elements of a launch XML file,
built by launch_ros's rules (jazzy, launch_ros/actions/node.py): the executable, its `args`
(split as a shell would), then `--ros-args -r __node:=NAME -r __ns:=/NS --params-file FILE`
with the node's <param>s in a temporary file keyed by its full name (values read as YAML), then
`-r from:=to` per <remap>. ROS is not installed here; this is what it would run.

usage: launch_ros_argv.py LAUNCH.xml PACKAGE_DIR WORK_DIR   (prints one JSON argv per line)
"""
import json
import shlex
import sys
import xml.etree.ElementTree as ET
from pathlib import Path


def yaml_scalar(text):
    """What launch_ros's yaml.safe_load makes of a <param value=...>, written back as YAML."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low
    try:
        float(text)
        return text.strip()
    except ValueError:
        return json.dumps(text)


def main():
    launch, pkg, work = Path(sys.argv[1]), Path(sys.argv[2]), Path(sys.argv[3])
    for i, node in enumerate(ET.parse(launch).getroot().iter("node")):
        exe = str(pkg / "scripts" / node.get("exec"))
        argv = [exe] + shlex.split(node.get("args", "")) + ["--ros-args"]
        name, ns = node.get("name"), node.get("namespace")
        ns = None if ns is None else "/" + ns.strip("/")
        if name:
            argv += ["-r", f"__node:={name}"]
        if ns:
            argv += ["-r", f"__ns:={ns}"]
        params = node.findall("param")
        if params:
            key = f"{ns}/{name}" if name and ns else "/**"
            f = work / f"launch_params_{i}"
            f.write_text(f"{key}:\n  ros__parameters:\n" +
                         "".join(f"    {p.get('name')}: {yaml_scalar(p.get('value'))}\n" for p in params))
            argv += ["--params-file", str(f)]
        for r in node.findall("remap"):
            argv += ["-r", f"{r.get('from')}:={r.get('to')}"]
        print(json.dumps(argv))


main()
