//! Contract: the Rust mirrors of the exchanged messages match `msgs/msg/*.msg` field by field (name,
//! type and order: CDR is positional, a mismatch is silent); their CDR bytes are the ones the CDR
//! rules give (pinned below, worked out by hand); every message survives a round trip; bad bytes are
//! refused with a reason, never a panic.

use dumpsim::cosim::messages::{
    decode_fluid_samples, decode_grain_states, Finish, FinishReason, FluidField, FluidSampleSet,
    GrainStates, Hello, CONTRACT_VERSION,
};
use dumpsim::cosim::topics::Topic;
use dumpsim::cosim::wire::{parse_msg, WireError, WireMessage};

fn check<T: WireMessage>(file: &str) {
    let path = format!("{}/msgs/msg/{file}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    let fields = parse_msg(&text);
    let ours: Vec<(String, String)> = T::FIELDS
        .iter()
        .map(|(t, n)| (t.to_string(), n.to_string()))
        .collect();
    assert_eq!(fields, ours, "{} against {path}", T::TYPE_NAME);
    assert!(T::TYPE_NAME.ends_with(&format!("/msg/{}", file.trim_end_matches(".msg"))));
}

#[test]
fn rust_mirrors_match_the_msg_files_field_by_field() {
    check::<GrainStates>("GrainStates.msg");
    check::<FluidSampleSet>("FluidSamples.msg");
    check::<Finish>("Finish.msg");
    check::<FluidField>("FluidField.msg");
    check::<Hello>("Hello.msg");
    check::<dumpsim::cosim::checkpoint::CheckpointPart>("Checkpoint.msg");
    // Every .msg file of the package has its mirror above.
    let mut files: Vec<String> =
        std::fs::read_dir(format!("{}/msgs/msg", env!("CARGO_MANIFEST_DIR")))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
    files.sort();
    assert_eq!(
        files,
        [
            "Checkpoint.msg",
            "Finish.msg",
            "FluidField.msg",
            "FluidSamples.msg",
            "GrainStates.msg",
            "Hello.msg"
        ]
    );
}

#[test]
fn every_recorded_schema_declares_the_fields_its_codec_writes() {
    // The schema a recording carries (the main definition, before its dependencies) against the
    // field table the encoder and decoder are derived from; this covers rosgraph_msgs/Clock too.
    for topic in Topic::ALL {
        let text = topic.schema_text();
        let main = text.split("\n=====").next().unwrap();
        let ours: Vec<(String, String)> = topic
            .fields()
            .iter()
            .map(|(t, n)| (t.to_string(), n.to_string()))
            .collect();
        assert_eq!(parse_msg(main), ours, "{}", topic.type_name());
    }
}

#[test]
fn grain_states_cdr_bytes_are_pinned() {
    // Contract version 4: a part of two grains from grain 4 of a step of 10.
    let m = GrainStates {
        version: 4,
        step: 2,
        time: 0.5,
        first: 4,
        total: 10,
        ids: vec![7, 9],
        x: vec![1.0, 2.0],
        ..Default::default()
    };
    let head = |version: u8| -> Vec<u8> {
        #[rustfmt::skip]
        let h = [
            vec![0x00, 0x01, 0x00, 0x00],                     // encapsulation: CDR little-endian
            vec![version, 0, 0, 0],                           // version (offset 0)
            vec![0, 0, 0, 0],                                 // padding to 8
            vec![2, 0, 0, 0, 0, 0, 0, 0],                     // step (offset 8)
            vec![0, 0, 0, 0, 0, 0, 0xE0, 0x3F],               // time = 0.5 (offset 16)
            vec![4, 0, 0, 0],                                 // first (offset 24)
            vec![10, 0, 0, 0],                                // total (offset 28)
            vec![2, 0, 0, 0, 7, 0, 0, 0, 9, 0, 0, 0],         // ids: count 2, 7, 9 (offset 32)
            vec![2, 0, 0, 0],                                 // x: count 2 (offset 44), then aligned at 48
            vec![0, 0, 0, 0, 0, 0, 0xF0, 0x3F],               // 1.0
            vec![0, 0, 0, 0, 0, 0, 0x00, 0x40],               // 2.0
            vec![0; 4 * 9],                                   // nine empty sequences: count 0 each
        ]
        .concat();
        h
    };
    // Version 4 appends y, vy, spin_x, spin_y, spin_z and fluid_fy: six more empty sequences.
    let expected = [head(4), vec![0; 4 * 6]].concat();
    assert_eq!(m.to_cdr(), expected);
    assert_eq!(GrainStates::from_cdr(&expected).unwrap(), m);
    assert_eq!(decode_grain_states(&expected).unwrap(), m);
    // A version-3 recording (2D, without the six) still decodes, to the same 2D message.
    let v3 = decode_grain_states(&head(3)).unwrap();
    assert_eq!(v3, GrainStates { version: 3, ..m });
    // The version-4 layout refuses the version-3 bytes: they end where its fields go on.
    assert!(GrainStates::from_cdr(&head(3)).is_err());
}

#[test]
fn grain_states_and_samples_of_versions_1_and_2_decode_as_whole_steps() {
    // The layout of contract versions 1 and 2 (no first, total), worked out by hand.
    #[rustfmt::skip]
    let v2: Vec<u8> = [
        vec![0x00, 0x01, 0x00, 0x00],                         // encapsulation
        vec![2, 0, 0, 0],                                     // version 2 (offset 0)
        vec![0, 0, 0, 0],                                     // padding to 8
        vec![2, 0, 0, 0, 0, 0, 0, 0],                         // step (offset 8)
        vec![0, 0, 0, 0, 0, 0, 0xE0, 0x3F],                   // time = 0.5 (offset 16)
        vec![2, 0, 0, 0, 7, 0, 0, 0, 9, 0, 0, 0],             // ids: count 2, 7, 9 (offset 24)
        vec![2, 0, 0, 0],                                     // x: count 2 (offset 36), aligned at 40
        vec![0, 0, 0, 0, 0, 0, 0xF0, 0x3F],                   // 1.0
        vec![0, 0, 0, 0, 0, 0, 0x00, 0x40],                   // 2.0
        vec![0; 4 * 9],                                       // nine empty sequences
    ]
    .concat();
    let m = decode_grain_states(&v2).unwrap();
    assert_eq!(
        (m.version, m.step, m.first, m.total, m.ids, m.x),
        (2, 2, 0, 2, vec![7, 9], vec![1.0, 2.0])
    );
    #[rustfmt::skip]
    let s1: Vec<u8> = [
        vec![0x00, 0x01, 0x00, 0x00],                         // encapsulation
        vec![1, 0, 0, 0, 0, 0, 0, 0],                         // version 1, padding
        vec![3, 0, 0, 0, 0, 0, 0, 0],                         // step 3
        vec![0, 0, 0, 0, 0, 0, 0xE0, 0x3F],                   // time 0.5
        vec![1, 0, 0, 0, 0, 0, 0, 0],                         // u: count 1 (offset 24), aligned at 32
        vec![0, 0, 0, 0, 0, 0, 0xF0, 0x3F],                   // 1.0
        vec![1, 0, 0, 0, 0, 0, 0, 0],                         // w: count 1 (offset 40), aligned at 48
        vec![0, 0, 0, 0, 0, 0, 0x00, 0x40],                   // 2.0
        vec![0, 0, 0, 0],                                     // density: empty
    ]
    .concat();
    let f = decode_fluid_samples(&s1).unwrap();
    assert_eq!(
        (
            f.version,
            f.step,
            f.first,
            f.total,
            f.u,
            f.w,
            f.density.len()
        ),
        (1, 3, 0, 1, vec![1.0], vec![2.0], 0)
    );
}

#[test]
fn truncated_or_foreign_bytes_are_refused_with_a_reason() {
    let s = FluidSampleSet {
        version: CONTRACT_VERSION,
        step: 3,
        time: 0.015,
        first: 0,
        total: 4,
        u: vec![0.1; 4],
        w: vec![0.0; 4],
        density: vec![1000.0; 4],
        ..Default::default()
    };
    let b = s.to_cdr();
    for cut in [0, 3, 10, b.len() / 2, b.len() - 1] {
        let e = FluidSampleSet::from_cdr(&b[..cut]).unwrap_err();
        assert!(
            matches!(e, WireError::Truncated { .. }),
            "cut at {cut}: {e}"
        );
    }
    let mut be = b.clone();
    be[1] = 0x00; // CDR big-endian
    assert!(matches!(
        FluidSampleSet::from_cdr(&be),
        Err(WireError::Encapsulation(_))
    ));
    // A count far beyond the buffer must not allocate or panic.
    let mut huge = b.clone();
    huge[4 + 32..4 + 36].copy_from_slice(&u32::MAX.to_le_bytes());
    assert!(FluidSampleSet::from_cdr(&huge).is_err());
    let mut f = Finish {
        version: 1,
        step: 1,
        time: 0.0,
        reason: FinishReason::Rest,
    }
    .to_cdr();
    *f.last_mut().unwrap() = 7;
    assert!(matches!(
        Finish::from_cdr(&f),
        Err(WireError::BadValue {
            field: "reason",
            value: 7
        })
    ));
}

/// `m` survives our CDR round trip; its serde mirror, serialised by cdr-encoding as ros2-client
/// does, gives our payload (the CDR after the 4-byte encapsulation header) and decodes back to `m`.
fn serde_route_gives_our_bytes<T>(m: &T)
where
    T: WireMessage + serde::Serialize + serde::de::DeserializeOwned + PartialEq + std::fmt::Debug,
{
    let ours = m.to_cdr();
    assert_eq!(&T::from_cdr(&ours).unwrap(), m, "{}", T::TYPE_NAME);
    let serde_bytes = cdr_encoding::to_vec::<_, byteorder::LittleEndian>(m).unwrap();
    assert_eq!(serde_bytes, ours[4..].to_vec(), "{}", T::TYPE_NAME);
    let (back, used) = cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(&ours[4..]).unwrap();
    assert_eq!(&back, m, "{}", T::TYPE_NAME);
    assert_eq!(used, ours.len() - 4, "{}", T::TYPE_NAME);
}

#[test]
fn every_message_type_round_trips_and_gives_the_same_bytes_by_the_serde_route() {
    serde_route_gives_our_bytes(&GrainStates {
        version: CONTRACT_VERSION,
        step: 5,
        time: 0.025,
        first: 3,
        total: 6,
        ids: vec![3, 1, 4],
        x: vec![1.0, 1.5, 2.0],
        z: vec![0.1, 0.2, 0.3],
        vx: vec![0.01; 3],
        vz: vec![-0.2; 3],
        omega: vec![3.0; 3],
        diameter: vec![0.003; 3],
        density: vec![2650.0; 3],
        fluid_fx: vec![1e-6; 3],
        fluid_fz: vec![2e-6; 3],
        contact_fz: vec![0.0, 1e-4, 2e-4],
        ..Default::default()
    });
    serde_route_gives_our_bytes(&FluidSampleSet {
        version: CONTRACT_VERSION,
        step: 5,
        time: 0.025,
        first: 0,
        total: 2,
        u: vec![0.1, -0.1],
        w: vec![0.0, 0.2],
        density: vec![1000.0, 1100.0],
        ..Default::default()
    });
    serde_route_gives_our_bytes(&FluidField {
        version: CONTRACT_VERSION,
        step: 6,
        time: 0.03,
        nx: 2,
        nz: 1,
        dx: 0.005,
        dz: 0.005,
        u: vec![0.0, 0.1, 0.0],
        w: vec![0.0, -0.1, 0.0, 0.1],
        pressure: vec![1.0, 2.0],
        density: vec![1000.0, 1010.0],
        ..Default::default()
    });
    // Strings: an odd length (padding after the terminating zero) and an empty one.
    serde_route_gives_our_bytes(&Hello {
        version: CONTRACT_VERSION,
        role: "fluid-done".into(),
        scenario: "".into(),
        scenario_digest: 0x0123_4567_89ab_cdef,
        grains: 300,
        interval: 0.005,
    });
    serde_route_gives_our_bytes(&Hello {
        version: CONTRACT_VERSION,
        role: "dem".into(),
        scenario: "paper-10cm".into(),
        scenario_digest: 1,
        grains: 7,
        interval: 0.005,
    });
    // Finish: the reason travels as its code, by both routes.
    for reason in [
        FinishReason::Rest,
        FinishReason::EndTime,
        FinishReason::Aborted,
    ] {
        serde_route_gives_our_bytes(&Finish {
            version: CONTRACT_VERSION,
            step: 99,
            time: 0.495,
            reason,
        });
    }
    // A code the contract does not define is refused by both routes, and named.
    let mut bad = Finish {
        version: 1,
        step: 0,
        time: 0.0,
        reason: FinishReason::Rest,
    }
    .to_cdr();
    *bad.last_mut().unwrap() = 9;
    assert_eq!(
        Finish::from_cdr(&bad),
        Err(WireError::BadValue {
            field: "reason",
            value: 9
        })
    );
    let serde_err = cdr_encoding::from_bytes::<Finish, byteorder::LittleEndian>(&bad[4..])
        .expect_err("code 9 is not a reason");
    assert!(
        serde_err
            .to_string()
            .contains("unknown finish reason code 9"),
        "{serde_err}"
    );
}
