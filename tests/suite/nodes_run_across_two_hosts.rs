//! Contract: the DEM and the fluid node can run on two hosts. Two network namespaces joined by a
//! veth pair (addresses 10.231.0.1 and .2, only inside them) stand for two machines; the DEM runs in
//! one and the fluid in the other, discovery over that link (`--discovery subnet`), and the run ends
//! on the final state of the single-host run, bit for bit; the link's byte counters show that the
//! exchange went over it.
//!
//! Everything happens inside an `unshare --net --mount` namespace of the test's own (the veth pair is
//! made there; `ip netns` keeps its names on a tmpfs over /run private to that mount namespace, so a
//! normal user can run it in a user namespace too), with its own ROS_DOMAIN_ID.

use crate::common;
use dumpsim::cosim::driver::{run_coupled, NoClock, Quiet};
use dumpsim::scenario::Scenario;

const SMALL: &str =
    "name = \"hosts\"\n[grains]\ncount = 60\n[run]\nend_time = 0.3\n[fluid]\ncell_size = 0.01\n";

#[test]
fn dem_and_fluid_in_two_namespaces_end_as_the_single_host_run() {
    let d = std::env::temp_dir().join(format!("dumpsim-hosts-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let f = d.join("s.toml");
    std::fs::write(&f, SMALL).unwrap();
    let reference = run_coupled(
        &Scenario::from_toml(SMALL, "s").unwrap(),
        &mut Quiet,
        &mut NoClock,
    )
    .unwrap();
    let exe = env!("CARGO_BIN_EXE_dumpsim");
    let node = |kind: &str| {
        format!(
            "env ROS_DOMAIN_ID=58 {exe} node {kind} --discovery subnet --scenario {f} --namespace /hosts --out {d}/{kind} > {d}/{kind}.log 2>&1",
            f = f.display(),
            d = d.display()
        )
    };
    let out = common::two_hosts(std::process::id() % 100_000, &node("dem"), &node("fluid"));
    let log = |n: &str| std::fs::read_to_string(d.join(n)).unwrap_or_default();
    let so = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(
        out.status.success()
            && common::printed::<i32>(&so, "a_status=") == 0
            && common::printed::<i32>(&so, "b_status=") == 0,
        "{so}{}\ndem: {}\nfluid: {}",
        String::from_utf8_lossy(&out.stderr),
        log("dem.log"),
        log("fluid.log")
    );
    let dem: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("dem/dem.json")).unwrap()).unwrap();
    let fluid: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("fluid/fluid.json")).unwrap())
            .unwrap();
    assert_eq!(
        dem["dump"]["digest"].as_str().unwrap(),
        reference.dump.digest
    );
    assert_eq!(
        fluid["fluid_digest"].as_str().unwrap(),
        reference.fluid_digest
    );
    // The grain states (60 grains × 10 arrays × 8 bytes a step) went out over the veth link, the
    // samples came back over it.
    let bytes = |key: &str| -> u64 { common::printed(&so, key) };
    let steps = dem["intervals"].as_u64().unwrap();
    println!(
        "{steps} steps over the veth link: {} bytes out of the DEM's host, {} bytes in",
        bytes("tx_bytes="),
        bytes("rx_bytes=")
    );
    assert!(bytes("tx_bytes=") > steps * 60 * 10 * 8, "{so}");
    assert!(bytes("rx_bytes=") > steps * 60 * 3 * 8, "{so}");
}
