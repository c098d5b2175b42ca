//! The labels CSV: round trip with the simulator's writer, line numbers in
//! every error, labels beyond a clip.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use rhvm_arcs::ArcsError;
use rhvm_arcs::labels::{
    LABELS_HEADER, Label, LabelKind, check_labels_in_clip, labels_from_sim, parse_labels_csv, write_labels_csv,
};
use rhvm_sim::{Preset, ThermalSimulator};

#[test]
fn simulator_labels_parse_back_exactly() {
    let sim = ThermalSimulator::preset_with_size(Preset::ThermalCalm, 1, 160, 120).unwrap();
    let sl = sim.event_labels(200).unwrap();
    assert!(!sl.is_empty());
    let mut buf = Vec::new();
    rhvm_sim::write_labels_csv(&mut buf, "calm1", &sl, true).unwrap();
    let text = String::from_utf8(buf).unwrap();
    let parsed = parse_labels_csv(&text).unwrap();
    let mut expected = labels_from_sim("calm1", &sl);
    for (i, l) in expected.iter_mut().enumerate() {
        l.line = i + 2;
    }
    assert_eq!(parsed, expected);
    check_labels_in_clip(&parsed, "calm1", 200, 160, 120).unwrap();
    // our writer gives the same text
    let mut ours = Vec::new();
    write_labels_csv(&mut ours, &parsed).unwrap();
    assert_eq!(String::from_utf8(ours).unwrap(), text);
}

#[test]
fn labels_beyond_the_clip_name_their_line() {
    let text =
        format!("{LABELS_HEADER}\n\n# a comment\na,0,10,1,1,5,5,blow\nb,3,99,1,1,5,5,wave\na,5,120,0,0,4,4,bird\n");
    let labels = parse_labels_csv(&text).unwrap();
    assert_eq!(labels.iter().map(|l| l.line).collect::<Vec<_>>(), vec![4, 5, 6]);
    match check_labels_in_clip(&labels, "a", 100, 640, 480) {
        Err(ArcsError::LabelBeyondClip { line, frame, frames, .. }) => {
            assert_eq!((line, frame, frames), (6, 120, 100));
        }
        other => panic!("{other:?}"),
    }
    // clip b: frame 99 of 100 frames is fine, of 99 frames it is not
    check_labels_in_clip(&labels, "b", 100, 640, 480).unwrap();
    let e = check_labels_in_clip(&labels, "b", 99, 640, 480).unwrap_err();
    assert!(e.to_string().contains("line 5"), "{e}");
    // a box outside the frame
    let e = check_labels_in_clip(&labels, "a", 200, 4, 480).unwrap_err();
    assert!(matches!(e, ArcsError::LabelOutsideImage { line: 4, .. }), "{e:?}");
}

#[test]
fn malformed_lines_are_typed_errors_with_line_numbers() {
    let cases = [
        ("a,0,10,1,1,5,5\n", 1, "fields"),
        ("a,0,10,1,1,5,5,blow,extra\n", 1, "fields"),
        ("x,0,1,1,1,1,1,blow\n,0,10,1,1,5,5,blow\n", 2, "empty clip"),
        ("a,-1,10,1,1,5,5,blow\n", 1, "start_frame"),
        ("a,0,ten,1,1,5,5,blow\n", 1, "end_frame"),
        ("a,10,5,1,1,5,5,blow\n", 1, "before"),
        ("a,0,5,1,1,0,5,blow\n", 1, "zero width"),
        ("a,0,5,1,1,5,5,whale\n", 1, "unknown kind"),
        ("a,0,5,4294967295,1,5,5,blow\n", 1, "beyond"),
        ("a,0,5,1,1,5,99999999999,blow\n", 1, "too large"),
        ("a,0,5,1,1,5,NaN,blow\n", 1, "`h`"),
        (&format!("{LABELS_HEADER}\na,0,5,1,1,5,5,blow\nb,0,5,1,1,5,5,Blow\n"), 3, "unknown kind"),
    ];
    for (text, line, what) in cases {
        match parse_labels_csv(text) {
            Err(ArcsError::LabelParse { line: l, reason }) => {
                assert_eq!(l, line, "{text:?}: {reason}");
                assert!(reason.contains(what), "{text:?}: {reason}");
            }
            other => panic!("{text:?}: {other:?}"),
        }
    }
    // an empty file is an empty list, a header alone too
    assert!(parse_labels_csv("").unwrap().is_empty());
    assert!(parse_labels_csv(LABELS_HEADER).unwrap().is_empty());
    // every kind round-trips by name
    for k in LabelKind::ALL {
        assert_eq!(LabelKind::from_name(k.name()), Some(k));
    }
    // a clip name with a comma cannot be written
    let bad =
        Label { clip: "a,b".into(), start_frame: 0, end_frame: 1, bbox: [0, 0, 1, 1], kind: LabelKind::Other, line: 0 };
    assert!(write_labels_csv(Vec::new(), &[bad]).is_err());
    // a missing file is an Io error naming it
    let e = rhvm_arcs::labels::read_labels_csv("/nonexistent/labels.csv").unwrap_err();
    assert!(e.to_string().contains("/nonexistent/labels.csv"));
}

#[test]
fn garbage_bytes_never_panic() {
    let mut state = 12345u64;
    for _ in 0..300 {
        let len = (state % 200) as usize;
        let mut s = String::new();
        for _ in 0..len {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let alphabet = b"0123456789,,,\n-ablowwave #x";
            let c = alphabet[(state >> 33) as usize % alphabet.len()];
            s.push(c as char);
        }
        let _ = parse_labels_csv(&s);
    }
}
