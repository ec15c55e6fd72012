//! The BVH reader's tests: small takes, numbers, cuts, and bytes that must never panic.

use super::*;

const SMALL: &str = "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n  JOINT Chest\n  {\n    OFFSET 0 10 0\n    CHANNELS 3 Zrotation Yrotation Xrotation\n    End Site\n    {\n      OFFSET 0 5 0\n    }\n  }\n}\nMOTION\nFrames: 2\nFrame Time: 0.0333333\n1 2 3 4 5 6 7 8 9\n-1 -2.5e1 3E-2 0 0 0 1.5 +2 .5\n";

#[test]
fn parses_a_small_take() {
    let m = parse(SMALL.as_bytes()).unwrap();
    assert_eq!(m.frames, 2);
    assert_eq!(m.skeleton.channels, 9);
    assert_eq!(m.skeleton.joints.len(), 2);
    assert_eq!(m.skeleton.joints[1].parent, Some(0));
    assert_eq!(m.skeleton.joints[1].first_channel, 6);
    assert_eq!(
        m.skeleton.joints[1].end_site,
        Some(Vec3::new(0.0, 5.0, 0.0))
    );
    assert_eq!(
        m.skeleton.joints[1].channels,
        vec![Channel::Zrotation, Channel::Yrotation, Channel::Xrotation]
    );
    assert_eq!(
        m.frame(1),
        &[-1.0, -25.0, 0.03, 0.0, 0.0, 0.0, 1.5, 2.0, 0.5]
    );
    assert!((m.frame_time - 0.0333333).abs() < 1e-9);
}

#[test]
fn crlf_and_tabs_parse_the_same() {
    let crlf = SMALL.replace('\n', "\r\n").replace("  ", "\t");
    assert_eq!(
        parse(crlf.as_bytes()).unwrap(),
        parse(SMALL.as_bytes()).unwrap()
    );
}

#[test]
fn errors_name_line_and_expectation() {
    let bad = SMALL.replace("OFFSET 0 10 0", "OFFSET 0 ten 0");
    let e = parse(bad.as_bytes()).unwrap_err();
    assert_eq!(e.line, 8);
    assert!(
        e.message.contains("OFFSET's y") && e.message.contains("`ten`"),
        "{e}"
    );

    let short = SMALL.replace("7 8 9\n", "7 8\n");
    let e = parse(short.as_bytes()).unwrap_err();
    assert_eq!(e.line, 19);
    assert!(e.message.contains("expected 9 values, found 8"), "{e}");

    let truncated = &SMALL[..SMALL.len() - 20];
    let e = parse(truncated.as_bytes()).unwrap_err();
    assert!(
        e.message.contains("expected 9 values") || e.message.contains("found only"),
        "{e}"
    );

    let lying = SMALL.replace("Frames: 2", "Frames: 99999999999");
    let e = parse(lying.as_bytes()).unwrap_err();
    assert!(e.message.contains("found only 2"), "{e}");

    let e = parse_file(Path::new("/nonexistent/x.bvh")).unwrap_err();
    assert!(e.to_string().starts_with("/nonexistent/x.bvh:"), "{e}");
    let nan = SMALL.replace("7 8 9", "7 nan 9");
    assert!(parse(nan.as_bytes()).unwrap_err().message.contains("`nan`"));
    let huge = SMALL.replace("7 8 9", "7 1e39 9");
    assert!(parse(huge.as_bytes()).is_err());
}

#[test]
fn extra_frames_are_refused_and_blank_lines_ignored() {
    let extra = format!("{SMALL}1 2 3 4 5 6 7 8 9\n");
    assert!(
        parse(extra.as_bytes())
            .unwrap_err()
            .message
            .contains("more frame lines")
    );
    let blank = format!("{SMALL}\n\n  \n");
    assert_eq!(parse(blank.as_bytes()).unwrap().frames, 2);
}

#[test]
fn numbers_match_the_standard_library() {
    for s in [
        "0",
        "-0",
        "1",
        "93.523",
        "-9.02016",
        "1.87007e-05",
        "5.1072e-06",
        "-4.3199e-07",
        "123456789.123",
        "0.000322201",
        "1e10",
        "1E+3",
        "12345678901234567890",
        "3.4e38",
        "0.1",
        "-0.53398",
        "88.9893",
    ] {
        let want: f32 = s.parse().unwrap();
        let got = parse_number(s.as_bytes()).unwrap();
        assert!(
            (got - want).abs() <= want.abs() * 2e-7,
            "{s}: {got} vs {want}"
        );
    }
    for s in [
        "", "-", ".", "e5", "1e", "1.2.3", "inf", "NaN", "0x10", "1e99",
    ] {
        assert!(parse_number(s.as_bytes()).is_none(), "{s}");
    }
}

#[test]
fn the_product_rounds_to_the_f32_the_quotient_rounds_to() {
    // A small xorshift: every mantissa size and power the fast path takes.
    let mut x = 0x9e37_79b9_7f4a_7c15u64;
    for _ in 0..2_000_000 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let m = ((x >> 11) >> (x % 53)) as f64;
        let k = (x % 23) as usize;
        assert_eq!(
            scaled_down(m, k) as f32,
            (m / POW10[k]) as f32,
            "{m} / 1e{k}"
        );
    }
}

#[test]
fn cut_copies_frame_lines_byte_for_byte() {
    let text = SMALL.replace("Frames: 2", "Frames: 3") + "9 8 7 6 5 4 3 2 1\n";
    let cut_bytes = cut(text.as_bytes(), 1, 2).unwrap();
    let s = String::from_utf8(cut_bytes.clone()).unwrap();
    assert!(s.contains("Frames: 2\n"));
    assert!(s.ends_with("-1 -2.5e1 3E-2 0 0 0 1.5 +2 .5\n9 8 7 6 5 4 3 2 1\n"));
    let full = parse(text.as_bytes()).unwrap();
    let part = parse(&cut_bytes).unwrap();
    assert_eq!(part.skeleton, full.skeleton);
    assert_eq!(part.data, full.data[9..]);
    assert!(cut(text.as_bytes(), 2, 3).is_err());
    assert!(cut(text.as_bytes(), 2, 1).is_err());
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(4000))]
    #[test]
    fn numbers_are_the_double_they_name_rounded_to_f32(
        int in "[0-9]{0,12}",
        frac in proptest::option::of("[0-9]{0,12}"),
        exp in proptest::option::of(-40i32..40),
        neg in proptest::bool::ANY,
    ) {
        let mut text = format!("{}{int}", if neg { "-" } else { "" });
        if let Some(f) = &frac {
            text += &format!(".{f}");
        }
        if let Some(e) = exp {
            text += &format!("e{e}");
        }
        let want = text.parse::<f64>().ok().map(|v| v as f32).filter(|v| v.is_finite());
        let digits = int.len() + frac.as_ref().map_or(0, String::len);
        let got = parse_number(text.as_bytes());
        if digits == 0 {
            proptest::prop_assert_eq!(got, None, "{}", text);
        } else {
            proptest::prop_assert_eq!(got, want, "{}", text);
        }
    }
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(2000))]
    #[test]
    fn never_panics_on_bytes(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..400)) {
        let _ = parse(&bytes);
        let _ = cut(&bytes, 0, 1);
    }

    #[test]
    fn never_panics_on_mutated_takes(pos in 0usize..400, len in 0usize..30, fill in proptest::num::u8::ANY) {
        let mut bytes = SMALL.as_bytes().to_vec();
        let p = pos.min(bytes.len());
        let e = (p + len).min(bytes.len());
        for b in &mut bytes[p..e] { *b = fill; }
        let _ = parse(&bytes);
        let _ = cut(&bytes, 0, 1);
        bytes.truncate(p);
        let _ = parse(&bytes);
    }
}
