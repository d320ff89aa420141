"""A dumpsim fluid node in Python, with plain DDS (Eclipse Cyclone DDS, `pip install cyclonedds`)
and no ROS install: quiescent water — zero velocity and the water density at every grain.

It implements the contract of msgs/README.md from that page alone:
* DDS topics `rt<ns>/hello`, `rt<ns>/grain_states`, `rt<ns>/fluid_samples`, `rt<ns>/finish`
  (ROS 2's name mangling of `<ns>/…`), types `dumpsim_msgs::msg::dds_::<Type>_`, reliable,
  volatile, keep-last 32 (512 on grain_states and fluid_samples), XCDR1 (plain CDR) encoding;
* handshake: publish Hello(role "fluid", version 4, the scenario digest) until the DEM's first
  grain states arrive; the digest is FNV-1a 64 of the scenario file's bytes;
* the GrainStates of step k come in parts (grains first .. first + len(x) - 1 of total); still water
  needs no other grain to answer one, so each part is answered by FluidSamples of step k for the same
  grains (same first and total, one entry per grain); a repeated part is answered again the same way;
* a 3D run's grain states (contract version 4) carry y as well: their samples carry v too, one entry
  per grain (a 2D run's leave v empty);
* on Finish: Hello(role "fluid-done"), then exit.

Run it in place of dumpsim's fluid node:
    dumpsim run --fluid-cmd "python3 examples/still_fluid_node.py --scenario {scenario} --namespace {namespace}"
or check it:
    dumpsim check-fluid-node --fluid-cmd "python3 examples/still_fluid_node.py --scenario {scenario} --namespace {namespace}"

Discovery stays on loopback (unicast to 127.0.0.1, no multicast), like dumpsim's own nodes, unless
CYCLONEDDS_URI is already set. ROS_DOMAIN_ID picks the domain.
"""

import argparse
import os
import sys
import time
import tomllib
from dataclasses import dataclass

if "CYCLONEDDS_URI" not in os.environ:
    os.environ["CYCLONEDDS_URI"] = (
        "<CycloneDDS><Domain id='any'><General>"
        "<Interfaces><NetworkInterface address='127.0.0.1'/></Interfaces>"
        "<AllowMulticast>false</AllowMulticast></General>"
        "<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>30</MaxAutoParticipantIndex>"
        "<Peers><Peer address='127.0.0.1'/></Peers></Discovery>"
        "</Domain></CycloneDDS>"
    )

from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.types import float64, sequence, uint8, uint32, uint64  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

CONTRACT_VERSION = 4
PARTED_DEPTH = 512  # keep-last depth of grain_states and fluid_samples


@dataclass
class Hello(IdlStruct, typename="dumpsim_msgs::msg::dds_::Hello_"):
    version: uint32
    role: str
    scenario: str
    scenario_digest: uint64
    grains: uint32
    interval: float64


@dataclass
class GrainStates(IdlStruct, typename="dumpsim_msgs::msg::dds_::GrainStates_"):
    version: uint32
    step: uint64
    time: float64
    first: uint32
    total: uint32
    ids: sequence[uint32]
    x: sequence[float64]
    z: sequence[float64]
    vx: sequence[float64]
    vz: sequence[float64]
    omega: sequence[float64]
    diameter: sequence[float64]
    density: sequence[float64]
    fluid_fx: sequence[float64]
    fluid_fz: sequence[float64]
    contact_fz: sequence[float64]
    y: sequence[float64]
    vy: sequence[float64]
    spin_x: sequence[float64]
    spin_y: sequence[float64]
    spin_z: sequence[float64]
    fluid_fy: sequence[float64]


@dataclass
class FluidSamples(IdlStruct, typename="dumpsim_msgs::msg::dds_::FluidSamples_"):
    version: uint32
    step: uint64
    time: float64
    first: uint32
    total: uint32
    u: sequence[float64]
    w: sequence[float64]
    density: sequence[float64]
    v: sequence[float64]


@dataclass
class Finish(IdlStruct, typename="dumpsim_msgs::msg::dds_::Finish_"):
    version: uint32
    step: uint64
    time: float64
    reason: uint8


def fnv1a64(data: bytes) -> int:
    h = 0xCBF29CE484222325
    for b in data:
        h ^= b
        h = (h * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenario", required=True, help="the scenario file dumpsim wrote (TOML)")
    p.add_argument("--namespace", default="/dumpsim")
    p.add_argument("--timeout", type=float, default=60.0, help="seconds without the DEM before giving up")
    a = p.parse_args()
    raw = open(a.scenario, "rb").read()
    scenario = tomllib.loads(raw.decode())
    rho_w = float(scenario.get("water", {}).get("density", 1000.0))
    ns = "/" + a.namespace.strip("/")
    domain = int(os.environ.get("ROS_DOMAIN_ID", "0"))

    def qos_of(depth):
        return Qos(
            Policy.Reliability.Reliable(duration(seconds=2)),
            Policy.Durability.Volatile,
            Policy.History.KeepLast(depth),
            Policy.DataRepresentation(use_cdrv0_representation=True),
        )

    qos, parted = qos_of(32), qos_of(PARTED_DEPTH)
    dp = DomainParticipant(domain)
    topic = lambda name, ty, q=qos: Topic(dp, f"rt{ns}/{name}", ty, qos=q)  # noqa: E731
    t_hello, t_states = topic("hello", Hello), topic("grain_states", GrainStates, parted)
    t_samples, t_finish = topic("fluid_samples", FluidSamples, parted), topic("finish", Finish)
    hello_out, samples_out = DataWriter(dp, t_hello, qos=qos), DataWriter(dp, t_samples, qos=parted)
    hello_in, states_in = DataReader(dp, t_hello, qos=qos), DataReader(dp, t_states, qos=parted)
    finish_in = DataReader(dp, t_finish, qos=qos)

    ours = Hello(CONTRACT_VERSION, "fluid", scenario.get("name", ""), fnv1a64(raw), 0,
                 float(scenario.get("coupling", {}).get("interval", 0.005)))
    step = None  # the last step answered
    answers = {}  # its parts answered, by first grain
    last_seen = time.monotonic()
    last_hello = 0.0
    while True:
        now = time.monotonic()
        if step is None and now - last_hello > 0.1:
            hello_out.write(ours)
            last_hello = now
        for h in hello_in.take(16):
            if getattr(h, "role", None) == "dem" and h.version != CONTRACT_VERSION:
                print(f"the DEM speaks contract version {h.version}, this node {CONTRACT_VERSION}", file=sys.stderr)
                return 1
        for f in finish_in.take(4):
            if not hasattr(f, "step"):
                continue
            done = Hello(CONTRACT_VERSION, "fluid-done", ours.scenario, ours.scenario_digest, 0, ours.interval)
            for _ in range(5):
                hello_out.write(done)
                time.sleep(0.02)
            print(f"finished at step {f.step} (reason {f.reason})")
            return 2 if f.reason == 2 else 0
        got = False
        for s in states_in.take(64):
            if not hasattr(s, "step"):
                continue
            got = True
            if step is not None and s.step < step:
                continue  # a part of a step answered before: the DEM has its answer
            if step is not None and s.step > step + 1:
                print(f"ignored grain states of step {s.step} (expected {step + 1})", file=sys.stderr)
                continue
            if s.step != step:
                step, answers = s.step, {}
            n = len(s.x)  # ids, diameter, density travel only at step 0 (contract version 2)
            ans = answers.get(s.first)
            if ans is None or len(ans.u) != n:  # a repeated part gets the same answer
                v = [0.0] * n if len(s.y) else []  # v only in a 3D run
                ans = FluidSamples(CONTRACT_VERSION, s.step, s.time, s.first, s.total,
                                   [0.0] * n, [0.0] * n, [rho_w] * n, v)
                answers[s.first] = ans
            samples_out.write(ans)
        if got:
            last_seen = time.monotonic()
        elif time.monotonic() - last_seen > a.timeout:
            print(f"no grain states for {a.timeout} s; is the DEM running on ROS_DOMAIN_ID {domain}, namespace {ns}?",
                  file=sys.stderr)
            return 1
        else:
            time.sleep(0.0005)


if __name__ == "__main__":
    sys.exit(main())
