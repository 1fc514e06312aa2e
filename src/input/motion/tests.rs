//! Tests across the readers: every real file of `shared/data/ground-motions` against the
//! table of its README, format detection, and a no-panic fuzz over truncated, garbled and
//! random inputs.

use std::path::PathBuf;

use super::*;
use crate::input::fuzz::{mutate, XorShift};
use crate::input::{AccelUnits, MotionFormat, ReadOptions, G_M_S2};

/// The shared data folder beside the repository, when this checkout has one.
fn shared_dir() -> Option<PathBuf> {
    Some(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/ground-motions"))
        .filter(|p| p.is_dir())
}

/// One row of the README's table.
struct Expected {
    file: &'static str,
    format: MotionFormat,
    channel: usize,
    npts: usize,
    dt: f64,
    /// Signed peak in the file's units (for K-NET after the count conversion).
    peak: f64,
    units: AccelUnits,
    t_peak: f64,
    /// Units the file does not state.
    given_units: Option<AccelUnits>,
}

// One argument per README column keeps the table below readable as the README's.
#[allow(clippy::too_many_arguments)]
const fn row(
    file: &'static str,
    format: MotionFormat,
    channel: usize,
    npts: usize,
    dt: f64,
    peak: f64,
    units: AccelUnits,
    t_peak: f64,
) -> Expected {
    Expected {
        file,
        format,
        channel,
        npts,
        dt,
        peak,
        units,
        t_peak,
        given_units: None,
    }
}

use AccelUnits::{Gal, G};
use MotionFormat::{Cosmos, Csv, DmgV2, Knet, PeerAt2, PlainText};

const TABLE: [Expected; 35] = [
    row(
        "elcentro-1940/RSN6_IMPVALL.I_I-ELC180.AT2",
        PeerAt2,
        0,
        5372,
        0.01,
        -0.2808,
        G,
        2.180,
    ),
    row(
        "elcentro-1940/RSN6_IMPVALL.I_I-ELC270.AT2",
        PeerAt2,
        0,
        5346,
        0.01,
        -0.21074,
        G,
        11.510,
    ),
    row(
        "elcentro-1940/RSN6_IMPVALL.I_I-ELC-UP.AT2",
        PeerAt2,
        0,
        5378,
        0.01,
        -0.17814,
        G,
        3.370,
    ),
    row(
        "elcentro-1940/IELC180.AT2",
        PeerAt2,
        0,
        4000,
        0.01,
        -0.31288,
        G,
        2.150,
    ),
    row(
        "elcentro-1940/I-ELC270.AT2",
        PeerAt2,
        0,
        4000,
        0.01,
        -0.21476,
        G,
        11.480,
    ),
    // The header's "PEAK ACCELERATION = 210.14200" is the magnitude; the sample is negative.
    row(
        "elcentro-1940/USACA47.035.txt",
        DmgV2,
        0,
        2674,
        0.02,
        -210.142,
        Gal,
        11.440,
    ),
    Expected {
        given_units: Some(G),
        ..row(
            "elcentro-1940/elcentro.txt",
            PlainText,
            0,
            1560,
            0.02,
            -0.31882,
            G,
            2.020,
        )
    },
    row(
        "elcentro-1940/elCentro_Peknold_ExampleScripts.AT2",
        PeerAt2,
        0,
        1559,
        0.02,
        -0.31882,
        G,
        2.020,
    ),
    row(
        "elcentro-1940/elCentro_Peknold_verification.at2",
        PeerAt2,
        0,
        1559,
        0.02,
        -0.31882,
        G,
        2.020,
    ),
    row(
        "elcentro-1940/elcentro_chopra.csv",
        Csv,
        0,
        1560,
        0.02,
        -0.31882,
        G,
        2.040,
    ),
    row(
        "kobe-1995/RSN1106_KOBE_KJM000.AT2",
        PeerAt2,
        0,
        7500,
        0.02,
        -0.83423,
        G,
        8.520,
    ),
    row(
        "kobe-1995/RSN1106_KOBE_KJM090.AT2",
        PeerAt2,
        0,
        7500,
        0.02,
        0.62966,
        G,
        8.440,
    ),
    row(
        "kobe-1995/RSN1106_KOBE_KJM-UP.AT2",
        PeerAt2,
        0,
        7500,
        0.02,
        0.33891,
        G,
        7.720,
    ),
    row(
        "kobe-1995/KOBE_NS",
        PlainText,
        0,
        2567,
        0.02,
        -818.02,
        Gal,
        4.820,
    ),
    row(
        "kobe-1995/kobe_JMA_FN-FP_FDZ.txt",
        PlainText,
        0,
        6000,
        0.005,
        -825.0,
        Gal,
        8.540,
    ),
    row(
        "kobe-1995/kobe_JMA_FN-FP_FDZ.txt",
        PlainText,
        1,
        6000,
        0.005,
        619.0,
        Gal,
        8.455,
    ),
    row(
        "kobe-1995/NIS090.AT2",
        PeerAt2,
        0,
        4096,
        0.01,
        -0.50275,
        G,
        7.090,
    ),
    row(
        "other/RSN763_LOMAP_GIL067.AT2",
        PeerAt2,
        0,
        7999,
        0.005,
        -0.35853,
        G,
        3.365,
    ),
    row(
        "other/RSN763_LOMAP_GIL337.AT2",
        PeerAt2,
        0,
        7999,
        0.005,
        -0.3266,
        G,
        3.930,
    ),
    row(
        "other/AOM0081801241951.NS",
        Knet,
        0,
        13800,
        0.01,
        36.185,
        Gal,
        31.260,
    ),
    row(
        "other/AOM0081801241951.EW",
        Knet,
        0,
        13800,
        0.01,
        -30.248,
        Gal,
        38.500,
    ),
    row(
        "other/AOM0081801241951.UD",
        Knet,
        0,
        13800,
        0.01,
        18.632,
        Gal,
        32.780,
    ),
    row(
        "other/NGNH311106302345.NS1",
        Knet,
        0,
        12000,
        0.01,
        -0.14102,
        Gal,
        16.420,
    ),
    row(
        "other/NGNH311106302345.EW1",
        Knet,
        0,
        12000,
        0.01,
        -0.19186,
        Gal,
        15.430,
    ),
    row(
        "other/NGNH311106302345.UD1",
        Knet,
        0,
        12000,
        0.01,
        -0.11893,
        Gal,
        14.030,
    ),
    row(
        "other/NGNH311106302345.NS2",
        Knet,
        0,
        12000,
        0.01,
        -0.61795,
        Gal,
        16.580,
    ),
    row(
        "other/NGNH311106302345.EW2",
        Knet,
        0,
        12000,
        0.01,
        0.70814,
        Gal,
        16.940,
    ),
    row(
        "other/NGNH311106302345.UD2",
        Knet,
        0,
        12000,
        0.01,
        0.67221,
        Gal,
        16.000,
    ),
    row(
        "other/us1000hyfh_akbmrp_AKBMR--n.1000hyfh.BNZ.--.acc.V2c",
        Cosmos,
        0,
        42000,
        0.005,
        -6.8515,
        Gal,
        76.215,
    ),
    row(
        "other/CE23837.V1C",
        Cosmos,
        0,
        13400,
        0.005,
        -0.10543,
        G,
        31.575,
    ),
    row(
        "other/CE23837.V1C",
        Cosmos,
        1,
        13400,
        0.005,
        0.048757,
        G,
        30.085,
    ),
    row(
        "other/CE23837.V1C",
        Cosmos,
        2,
        13400,
        0.005,
        -0.059022,
        G,
        32.075,
    ),
    row(
        "other/ce36456p_CE36456.V2",
        DmgV2,
        0,
        3251,
        0.02,
        -267.96,
        Gal,
        10.940,
    ),
    row(
        "other/ce36456p_CE36456.V2",
        DmgV2,
        1,
        3250,
        0.02,
        -94.805,
        Gal,
        11.680,
    ),
    row(
        "other/ce36456p_CE36456.V2",
        DmgV2,
        2,
        3250,
        0.02,
        -256.23,
        Gal,
        7.740,
    ),
];

fn read_shared(dir: &std::path::Path, e: &Expected) -> Record {
    let bytes = std::fs::read(dir.join(e.file)).unwrap_or_else(|err| panic!("{}: {err}", e.file));
    let name = e.file.rsplit('/').next().unwrap_or(e.file);
    assert_eq!(detect_format(&bytes, name).unwrap(), e.format, "{}", e.file);
    let options = ReadOptions {
        units: e.given_units,
        ..ReadOptions::default()
    };
    read_record(&bytes, name, &options).unwrap_or_else(|err| panic!("{err}"))
}

fn check_row(record: &Record, e: &Expected) {
    let c = &record.components[e.channel];
    let what = format!("{} [{}]", e.file, e.channel + 1);
    assert_eq!(record.metadata.format, Some(e.format), "{what}");
    assert_eq!(c.accel_m_s2.len(), e.npts, "{what}: npts");
    assert!((c.dt_s - e.dt).abs() < 1e-9, "{what}: dt {}", c.dt_s);
    let (index, value) = peak(&c.accel_m_s2).unwrap();
    let expected = e.peak * e.units.to_m_s2();
    assert!(
        (value - expected).abs() <= 1e-3 * expected.abs(),
        "{what}: PGA {value} m/s^2, expected {expected}"
    );
    let t = index as f64 * c.dt_s;
    assert!(
        (t - e.t_peak).abs() < 1e-6,
        "{what}: t(PGA) {t}, expected {}",
        e.t_peak
    );
}

#[test]
fn every_real_file_matches_the_readme_table() {
    let Some(dir) = shared_dir() else {
        eprintln!("skipping: ../shared/data/ground-motions not found");
        return;
    };
    for e in &TABLE {
        let record = read_shared(&dir, e);
        check_row(&record, e);
    }
}

#[test]
fn real_file_metadata() {
    let Some(dir) = shared_dir() else {
        eprintln!("skipping: ../shared/data/ground-motions not found");
        return;
    };
    let read = |e: &Expected| read_shared(&dir, e);
    let up = read(&TABLE[2]);
    assert_eq!(up.components[0].name, "UP");
    assert!(up.components[0].vertical);
    let elc180 = read(&TABLE[0]);
    assert_eq!(elc180.components[0].azimuth_deg, Some(180.0));
    assert_eq!(
        elc180.metadata.station.as_deref(),
        Some("El Centro Array #9")
    );
    assert_eq!(read(&TABLE[1]).components[0].azimuth_deg, Some(270.0));
    assert_eq!(read(&TABLE[10]).components[0].azimuth_deg, Some(0.0));

    let kobe_ns = read(&TABLE[13]);
    assert_eq!(kobe_ns.components[0].name, "NS");

    for e in TABLE.iter().filter(|e| e.format == Knet) {
        let r = read(e);
        assert!(
            r.metadata
                .notes
                .iter()
                .any(|n| n.contains("reproduces the header")),
            "{}: {:?}",
            e.file,
            r.metadata.notes
        );
    }
    let ns = read(&TABLE[19]);
    assert_eq!(ns.components[0].azimuth_deg, Some(0.0));
    assert_eq!(ns.metadata.station.as_deref(), Some("AOM008"));
    assert!(read(&TABLE[21]).components[0].vertical);
    assert_eq!(read(&TABLE[22]).components[0].name, "NS1 (borehole)");
    assert_eq!(read(&TABLE[27]).components[0].name, "UD2 (surface)");

    let v2 = read(&TABLE[28]);
    assert_eq!(v2.components[0].name, "BNZ");
    assert!(v2.components[0].vertical);
    let v1 = read(&TABLE[29]);
    let orientations: Vec<(Option<f64>, bool)> = v1
        .components
        .iter()
        .map(|c| (c.azimuth_deg, c.vertical))
        .collect();
    assert_eq!(
        orientations,
        [(Some(0.0), false), (None, true), (Some(90.0), false)]
    );

    let dmg = read(&TABLE[32]);
    let names: Vec<&str> = dmg.components.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["90 DEG", "UP", "0 DEG"]);
    assert_eq!(
        dmg.metadata.start_time.as_deref(),
        Some("05/02/83, 16:42:48.2 PDT")
    );
    let caltech = read(&TABLE[5]);
    assert_eq!(caltech.components[0].azimuth_deg, Some(270.0));
    assert!(caltech.metadata.notes.iter().any(|n| n.contains("Caltech")));
}

#[test]
fn detection_of_written_samples_and_refusals() {
    let detect = |text: &str, name: &str| detect_format(text.as_bytes(), name);
    assert_eq!(detect("{\"dt_s\": 0.01}", "a").unwrap(), MotionFormat::Json);
    assert_eq!(
        detect("time,acc (g)\n0,1\n", "a.txt").unwrap(),
        MotionFormat::Csv
    );
    assert_eq!(
        detect("time acc\n0 1\n", "a.txt").unwrap(),
        MotionFormat::Csv
    );
    assert_eq!(
        detect("# dt=0.01\n1\n2\n", "a").unwrap(),
        MotionFormat::PlainText
    );
    assert_eq!(
        detect("\u{FEFF}0 1\r\n0.01 2\r\n", "a").unwrap(),
        MotionFormat::PlainText
    );
    let e = detect("", "a.AT2").unwrap_err().to_string();
    assert!(e.contains("empty file"), "{e}");
    let e = detect("\u{1A}\u{1A}", "a").unwrap_err().to_string();
    assert!(e.contains("empty file"), "{e}");
    let e = detect("hello\nworld\n", "a.AT2").unwrap_err().to_string();
    assert!(
        e.contains("unknown format") && e.contains("COSMOS") && e.contains("named .AT2"),
        "{e}"
    );
    let e = detect("UNCORRECTED ACCELEROGRAM ...\n", "a.V1")
        .unwrap_err()
        .to_string();
    assert!(e.contains("Volume 1"), "{e}");
}

#[test]
fn bytes_are_handled_robustly() {
    let at2 = "PEER NGA STRONG MOTION DATABASE RECORD\r\nX, 1/1/2000, S, 90\r\nACCELERATION TIME SERIES IN UNITS OF G\r\n\
               NPTS=      3, DT=   .0100 SEC,\r\n   .1E-01\t .2E-01   .3E-01\r\n\u{1A}\u{1A}\u{1A}";
    let mut bytes = vec![0xEF, 0xBB, 0xBF];
    bytes.extend_from_slice(at2.as_bytes());
    let r = read_record(&bytes, "a.AT2", &ReadOptions::default()).unwrap();
    assert_eq!(r.components[0].accel_m_s2.len(), 3);

    let cr_only = at2.replace("\r\n", "\r");
    assert_eq!(
        read_record(cr_only.as_bytes(), "a", &ReadOptions::default())
            .unwrap()
            .components[0]
            .accel_m_s2
            .len(),
        3
    );

    // Latin-1 in a header line is replaced and noted; in data it is an error at its line.
    let mut latin = at2.replace("X, 1/1", "M\u{0}xico, 1/1").into_bytes();
    let pos = latin.iter().position(|&b| b == 0).unwrap();
    latin[pos] = 0xE9;
    let r = read_record(&latin, "a", &ReadOptions::default()).unwrap();
    assert!(
        r.metadata.notes[0].contains("line 2") && r.metadata.notes[0].contains("not UTF-8"),
        "{:?}",
        r.metadata.notes
    );
    let mut bad_data = at2.replace(".2E-01", ".2E-0\u{0}").into_bytes();
    let pos = bad_data.iter().position(|&b| b == 0).unwrap();
    bad_data[pos] = 0xFF;
    let e = read_record(&bad_data, "a", &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("line 5") && e.contains("not UTF-8"), "{e}");

    let utf16: Vec<u8> = [0xFF, 0xFE]
        .into_iter()
        .chain(
            "time,acc (g)\n0,1\n0.01,2\n"
                .encode_utf16()
                .flat_map(u16::to_le_bytes),
        )
        .collect();
    let r = read_record(&utf16, "a.csv", &ReadOptions::default()).unwrap();
    assert_eq!(r.components[0].accel_m_s2, [G_M_S2, 2.0 * G_M_S2]);
}

type Reader = fn(&str, &str, &ReadOptions) -> Result<Record, crate::input::InputError>;

#[test]
fn every_reader_refuses_empty_input() {
    let readers: [Reader; 7] = [
        read_peer_at2,
        read_knet,
        read_cosmos,
        read_dmg_v2,
        read_plain_text,
        read_csv,
        read_json,
    ];
    for read in readers {
        let e = read(" \r\n\u{1A}", "e.dat", &ReadOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("e.dat: empty file"), "{e}");
    }
}

#[test]
fn files_over_the_cap_are_refused() {
    let e = check_size(MAX_FILE_BYTES + 1, "big.AT2")
        .unwrap_err()
        .to_string();
    assert!(e.contains("big.AT2") && e.contains("256 MiB"), "{e}");
    assert!(check_size(MAX_FILE_BYTES, "ok").is_ok());
}

#[test]
fn forced_format_mismatch_explains() {
    let opts = ReadOptions {
        format: Some(MotionFormat::Knet),
        ..ReadOptions::default()
    };
    let e = read_record(b"1 2 3\n", "a", &opts).unwrap_err().to_string();
    assert!(e.contains("Sampling Freq"), "{e}");
}

const ALL_FORMATS: [MotionFormat; 7] = [
    MotionFormat::PeerAt2,
    MotionFormat::Knet,
    MotionFormat::Cosmos,
    MotionFormat::DmgV2,
    MotionFormat::PlainText,
    MotionFormat::Csv,
    MotionFormat::Json,
];

/// Runs every way of reading; the only assertion is that nothing panics.
fn read_every_way(bytes: &[u8], forced: bool) {
    let lenient = ReadOptions {
        units: Some(AccelUnits::G),
        dt_s: Some(0.01),
        ..ReadOptions::default()
    };
    let _ = detect_format(bytes, "fuzz.AT2");
    let _ = read_record(bytes, "fuzz", &ReadOptions::default());
    let _ = read_record(bytes, "fuzz.csv", &lenient);
    if forced {
        for format in ALL_FORMATS {
            let options = ReadOptions {
                format: Some(format),
                ..lenient.clone()
            };
            let _ = read_record(bytes, "fuzz", &options);
        }
    }
}

#[test]
fn no_panic_on_truncated_garbled_or_random_input() {
    let mut rng = XorShift(0x9E37_79B9_7F4A_7C15);
    if let Some(dir) = shared_dir() {
        let mut files: Vec<&str> = TABLE.iter().map(|e| e.file).collect();
        files.dedup();
        for file in files {
            let bytes = std::fs::read(dir.join(file)).unwrap();
            fuzz_prefixes(&bytes);
            fuzz_mutations(&bytes[..bytes.len().min(6000)], &mut rng);
        }
    } else {
        eprintln!("skipping real-file prefixes: ../shared/data/ground-motions not found");
    }
    for _ in 0..300 {
        let len = rng.below(3000);
        let garbage: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
        read_every_way(&garbage, true);
    }
    for seed in [
        "NPTS= 18446744073709551615, DT= .01\n1 2\n",
        "Corrected acceleration (Format v01.20 with 18446744073709551615 text lines)\n",
        "CORRECTED ACCELEROGRAM\n 99999999999 POINTS OF ACCEL DATA EQUALLY SPACED AT .02 SEC\n1\n",
        "1 2\n3 4\n,,,\n",
        ",,,\n,,\n",
        "0.02 0.5\n1e308 1e308 1e308\n",
        "{\"components\": [{\"accel\": [1e308]}], \"dt_s\": 1e-320, \"units\": \"g\"}",
        "[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[[",
    ] {
        read_every_way(seed.as_bytes(), true);
    }
}

/// Every real file cut at many points, read every way.
fn fuzz_prefixes(bytes: &[u8]) {
    let mut cuts: Vec<usize> = (0..12).map(|k| (k * 137) % 4000).collect();
    cuts.extend((1..14).map(|k| bytes.len() * k / 14));
    cuts.push(bytes.len());
    for cut in cuts {
        let prefix = &bytes[..cut.min(bytes.len())];
        read_every_way(prefix, cut <= 4000 || cut == bytes.len());
    }
}

/// The top of a real file with random bytes replaced, inserted or removed.
fn fuzz_mutations(head: &[u8], rng: &mut XorShift) {
    for _ in 0..12 {
        read_every_way(&mutate(head, rng), true);
    }
}
