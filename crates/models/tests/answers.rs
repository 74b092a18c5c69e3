//! A corpus of awkward and malformed model answers: each is read correctly
//! or refused with an error that says what was wrong, never a panic.

use pa_core::VerdictKind;
use pa_models::answer::{parse_plan, parse_verdict, parse_video_prompt};

/// (answer, expected subtask names, or the error's expected words).
const PLANS: &[(&str, Result<&[&str], &str>)] = &[
    (r#"{"subtasks":[{"name":"grasp","description":"close on the cube"},{"name":"lift","description":"raise it"}]}"#, Ok(&["grasp", "lift"])),
    ("```json\n{\"subtasks\": [{\"name\": \"reach\", \"description\": \"move over the cube\"}]}\n```", Ok(&["reach"])),
    ("```\n{\"subtasks\": [{\"name\": \"reach\", \"description\": \"d\"}]}\n```", Ok(&["reach"])),
    ("Sure! Here is the plan:\n{\"subtasks\": [{\"name\": \"push\", \"description\": \"push the box\"}]}\nLet me know if you need more.", Ok(&["push"])),
    ("{'subtasks': [{'name': 'grasp', 'description': 'grip it'}]}", Ok(&["grasp"])),
    (r#"{"subtasks": [{"name": "grasp", "description": "grip it",},],}"#, Ok(&["grasp"])),
    (r#"{"subtasks": ["reach the ball", "grasp the ball", "lift the ball"]}"#, Ok(&["reach the ball", "grasp the ball", "lift the ball"])),
    (r#"[{"name": "a", "description": "x"}, {"name": "b", "description": "y"}]"#, Ok(&["a", "b"])),
    (r#"{"steps": [{"title": "open drawer", "details": "pull the handle"}]}"#, Ok(&["open drawer"])),
    (r#"{"subtasks": [{"description": "Move the left gripper above the red cube."}]}"#, Ok(&["Move the left gripper above the"])),
    (r#"{"subtasks": [{"name": "grasp"}]}"#, Ok(&["grasp"])),
    ("{\u{201c}subtasks\u{201d}: [{\u{201c}name\u{201d}: \u{201c}lift\u{201d}, \u{201c}description\u{201d}: \u{201c}up\u{201d}}]}", Ok(&["lift"])),
    (r#"{"subtasks": [{"name": "grasp", "description": "grip", "done": True, "note": None}]}"#, Ok(&["grasp"])),
    ("{\n  // the plan\n  \"subtasks\": [{\"name\": \"lift\", \"description\": \"up\"}]\n}", Ok(&["lift"])),
    (r#"{"subtasks": [{"name": "say \"hi\" {now}", "description": "braces } in a string"}]}"#, Ok(&["say \"hi\" {now}"])),
    (r#"{"reasoning": "the cube is left", "subtasks": [{"name": "grasp", "description": "d"}], "confidence": 0.9}"#, Ok(&["grasp"])),
    (r#"{"subtasks": []}"#, Err("no subtasks")),
    (r#"{"plan": "first grasp, then lift"}"#, Err("no \"subtasks\" list")),
    (r#"{"subtasks": [{"id": 1}]}"#, Err("subtask 1")),
    ("I'm sorry, but I can't help with controlling this robot.", Err("declined")),
    ("", Err("empty")),
    (r#"{"subtasks": [{"name": "grasp", "description": "d"}"#, Err("cut off")),
    ("The robot should first reach and then grasp.", Err("no JSON")),
];

#[test]
fn plans_are_read_or_refused_clearly() {
    for (text, expected) in PLANS {
        let got = parse_plan(text);
        match (expected, &got) {
            (Ok(names), Ok(subtasks)) => {
                let got_names: Vec<&str> = subtasks.iter().map(|s| s.name.as_str()).collect();
                assert_eq!(&got_names, names, "answer: {text}");
                assert!(subtasks.iter().all(|s| !s.description.is_empty()), "{text}");
            }
            (Err(words), Err(e)) => assert!(
                e.contains(words),
                "answer {text:?} gave {e:?}, wanted {words:?}"
            ),
            _ => panic!("answer {text:?}: expected {expected:?}, got {got:?}"),
        }
    }
}

#[test]
fn a_plan_of_too_many_subtasks_is_refused() {
    let items: Vec<String> = (0..25).map(|i| format!("\"step {i}\"")).collect();
    let e = parse_plan(&format!("{{\"subtasks\": [{}]}}", items.join(","))).unwrap_err();
    assert!(e.contains("25 subtasks"), "{e}");
}

const PROMPTS: &[(&str, Result<&str, &str>)] = &[
    (
        r#"{"prompt": "The left arm lifts the red cube."}"#,
        Ok("The left arm lifts the red cube."),
    ),
    (
        "```json\n{\"prompt\": \"Static camera. The right gripper closes.\"}\n```",
        Ok("Static camera. The right gripper closes."),
    ),
    (
        "{'video_prompt': 'Both arms squeeze the ball'}",
        Ok("Both arms squeeze the ball"),
    ),
    (
        "\"The robot pushes the box forward.\"",
        Ok("The robot pushes the box forward."),
    ),
    (r#"{"prompt": "   "}"#, Err("empty")),
    (r#"{"caption": "x"}"#, Err("no \"prompt\"")),
    ("I cannot generate that.", Err("declined")),
];

#[test]
fn video_prompts_are_read_or_refused_clearly() {
    for (text, expected) in PROMPTS {
        match (expected, parse_video_prompt(text)) {
            (Ok(want), Ok(got)) => assert_eq!(&got, want, "{text}"),
            (Err(words), Err(e)) => assert!(e.contains(words), "{text:?} gave {e:?}"),
            (_, got) => panic!("{text:?}: expected {expected:?}, got {got:?}"),
        }
    }
}

/// (answer, expected verdict and reason, or the error's expected words).
type VerdictCase = (
    &'static str,
    Result<(VerdictKind, &'static str), &'static str>,
);

const VERDICTS: &[VerdictCase] = &[
    (r#"{"verdict": "continue", "reason": "the cube is held"}"#, Ok((VerdictKind::Continue, "the cube is held"))),
    (r#"{"verdict": "RETRY", "reason": "missed"}"#, Ok((VerdictKind::Retry, "missed"))),
    (r#"{"verdict": "re-plan", "reason": "the cube moved"}"#, Ok((VerdictKind::Replan, "the cube moved"))),
    (r#"{"verdict": "Abort.", "reason": "fell off"}"#, Ok((VerdictKind::Abort, "fell off"))),
    (r#"{"verdict": "success"}"#, Ok((VerdictKind::Continue, "no reason given"))),
    (r#"{"decision": "try again", "explanation": "gripper open"}"#, Ok((VerdictKind::Retry, "gripper open"))),
    ("Looking at the images, the ball is lifted.\n```json\n{\"verdict\": \"continue\", \"reason\": \"lifted\"}\n```", Ok((VerdictKind::Continue, "lifted"))),
    ("{'verdict': 'replan', 'reason': 'the plate slid',}", Ok((VerdictKind::Replan, "the plate slid"))),
    (r#"{"verdict": "give up", "reason": "broken"}"#, Ok((VerdictKind::Abort, "broken"))),
    (r#"{"verdict": "maybe", "reason": "unclear"}"#, Err("unknown verdict \"maybe\"")),
    (r#"{"reason": "the cube is held"}"#, Err("no \"verdict\"")),
    (r#"{"verdict": 3}"#, Err("no \"verdict\"")),
    ("continue", Ok((VerdictKind::Continue, "no reason given"))),
    ("The robot did fine.", Err("no JSON")),
    ("{\"verdict\": \"continue\", \"reason\": \"cut off mid", Err("cut off")),
];

#[test]
fn verdicts_are_read_or_refused_clearly() {
    for (text, expected) in VERDICTS {
        match (expected, parse_verdict(text)) {
            (Ok((kind, reason)), Ok(v)) => {
                assert_eq!(v.kind, *kind, "{text}");
                assert_eq!(v.reason, *reason, "{text}");
            }
            (Err(words), Err(e)) => assert!(e.contains(words), "{text:?} gave {e:?}"),
            (_, got) => panic!("{text:?}: expected {expected:?}, got {got:?}"),
        }
    }
}

#[test]
fn the_corpus_is_large_enough() {
    assert!(PLANS.len() + PROMPTS.len() + VERDICTS.len() >= 30);
}

#[test]
fn arbitrary_bytes_never_panic() {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let alphabet = b"{}[]\"':,`\\ abcxyz0123\n";
    for _ in 0..2000 {
        let len = (state % 60) as usize;
        let text: String = (0..len)
            .map(|_| {
                state ^= state << 13;
                state ^= state >> 7;
                state ^= state << 17;
                alphabet[(state % alphabet.len() as u64) as usize] as char
            })
            .collect();
        let _ = parse_plan(&text);
        let _ = parse_verdict(&text);
        let _ = parse_video_prompt(&text);
    }
}
