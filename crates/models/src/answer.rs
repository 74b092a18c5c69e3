//! Defensive reading of model answers. Models wrap JSON in code fences or
//! prose, use single quotes, leave trailing commas, pick their own words for
//! a verdict or leave fields out; each reader takes what is usable and says
//! exactly what is not, so the corrective re-ask can quote it.

use pa_core::{Subtask, Verdict, VerdictKind};
use serde_json::Value;

/// Most subtasks a plan may have; more means the model rambled.
pub const MAX_SUBTASKS: usize = 20;

/// The first JSON object or array found in `text`: the whole text, then each
/// fenced block, then each balanced `{...}` or `[...]` span, read strictly
/// first and then as JSON5 (single quotes, trailing commas, comments).
pub fn extract_json(text: &str) -> Result<Value, String> {
    let text = normalise_quotes(text);
    let mut first_error = None;
    let (spans, cut_off) = candidates(&text);
    for candidate in spans {
        match parse_lenient(candidate) {
            Ok(v @ (Value::Object(_) | Value::Array(_))) => return Ok(v),
            Ok(_) => {}
            Err(e) if candidate.starts_with(['{', '[']) => {
                first_error.get_or_insert(e);
            }
            Err(_) => {}
        }
    }
    if cut_off {
        return Err(
            "the JSON in the answer could not be read: it is cut off (a bracket is never closed)"
                .into(),
        );
    }
    if text.trim().is_empty() {
        return Err("the answer is empty".into());
    }
    if let Some(refusal) = refusal(&text) {
        return Err(format!("the model declined: \"{refusal}\""));
    }
    Err(match first_error {
        Some(e) => format!("the JSON in the answer could not be read: {e}"),
        None => "the answer contains no JSON object".into(),
    })
}

/// Subtasks from `{"subtasks":[{"name","description"}]}`, also accepting
/// `steps` or `plan` as the key, a bare list, and strings as items.
pub fn parse_plan(text: &str) -> Result<Vec<Subtask>, String> {
    let v = extract_json(text)?;
    let list = match &v {
        Value::Array(items) => items,
        Value::Object(_) => ["subtasks", "steps", "plan", "tasks"]
            .iter()
            .find_map(|k| v.get(*k).and_then(Value::as_array))
            .ok_or("the object has no \"subtasks\" list")?,
        _ => unreachable!("extract_json returns objects and arrays"),
    };
    if list.is_empty() {
        return Err("the plan has no subtasks".into());
    }
    if list.len() > MAX_SUBTASKS {
        return Err(format!(
            "the plan has {} subtasks; at most {MAX_SUBTASKS} are expected",
            list.len()
        ));
    }
    list.iter()
        .enumerate()
        .map(|(i, item)| subtask(item).map_err(|e| format!("subtask {}: {e}", i + 1)))
        .collect()
}

fn subtask(item: &Value) -> Result<Subtask, String> {
    let text_of = |keys: &[&str]| {
        keys.iter()
            .find_map(|k| item.get(*k).and_then(Value::as_str))
            .map(|s| s.trim().to_string())
            .filter(|s| !s.is_empty())
    };
    let (name, description) = match item {
        Value::String(s) if !s.trim().is_empty() => (Some(s.trim().to_string()), None),
        Value::Object(_) => (
            text_of(&["name", "title", "subtask", "step"]),
            text_of(&["description", "details", "desc", "instruction", "goal"]),
        ),
        _ => (None, None),
    };
    match (name, description) {
        (Some(n), Some(d)) => Ok(Subtask {
            name: n,
            description: d,
        }),
        (Some(n), None) => Ok(Subtask {
            description: n.clone(),
            name: n,
        }),
        (None, Some(d)) => Ok(Subtask {
            name: short_name(&d),
            description: d,
        }),
        (None, None) => Err(format!("no \"name\" or \"description\" in {item}")),
    }
}

fn short_name(description: &str) -> String {
    let words: Vec<&str> = description.split_whitespace().take(6).collect();
    words
        .join(" ")
        .trim_end_matches(['.', ',', ';'])
        .to_string()
}

/// The video prompt from `{"prompt": "..."}` (or `video_prompt`, `text`),
/// or plain prose when the answer has no JSON at all.
pub fn parse_video_prompt(text: &str) -> Result<String, String> {
    let prompt = match extract_json(text) {
        Ok(v) => ["prompt", "video_prompt", "text", "description"]
            .iter()
            .find_map(|k| v.get(*k).and_then(Value::as_str))
            .map(str::to_string)
            .ok_or_else(|| format!("the object has no \"prompt\" text: {}", excerpt(&v)))?,
        Err(e) => {
            let plain = text.trim().trim_matches(['"', '\'', '`']).trim();
            if plain.is_empty() || plain.contains('{') || refusal(plain).is_some() {
                return Err(e);
            }
            plain.to_string()
        }
    };
    let prompt = prompt.trim().to_string();
    if prompt.is_empty() {
        return Err("the prompt is empty".into());
    }
    Ok(prompt)
}

/// The verdict from `{"verdict": "...", "reason": "..."}`; common synonyms
/// of the four words are understood, anything else is refused.
pub fn parse_verdict(text: &str) -> Result<Verdict, String> {
    let bare = text.trim().trim_matches(['"', '\'', '`', '.', '*']);
    if !bare.is_empty() && !bare.contains(char::is_whitespace) {
        if let Ok(kind) = verdict_word(bare) {
            return Ok(Verdict::new(kind, "no reason given"));
        }
    }
    let v = extract_json(text)?;
    let word = ["verdict", "decision", "action", "status", "result"]
        .iter()
        .find_map(|k| v.get(*k).and_then(Value::as_str))
        .ok_or_else(|| format!("the object has no \"verdict\": {}", excerpt(&v)))?;
    let kind = verdict_word(word)?;
    let reason = ["reason", "explanation", "rationale", "why"]
        .iter()
        .find_map(|k| v.get(*k).and_then(Value::as_str))
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "no reason given".to_string());
    Ok(Verdict::new(kind, reason))
}

/// A critic's scores (0 to 100) and reasons for `count` candidates, from
/// `{"candidates": [{"candidate": 1, "score": 85, "reason": "..."}]}` (or
/// `scores`, `results`, a bare list; `index` or `id` for the number, in
/// order where none is given; a score as a string or out of 100 as "85%").
/// Refused when an entry has no usable score, a score is outside 0 to 100,
/// or the answer does not cover exactly `count` candidates.
pub fn parse_critique(text: &str, count: usize) -> Result<Vec<(f64, String)>, String> {
    let v = extract_json(text)?;
    let items = match &v {
        Value::Array(items) => items.clone(),
        Value::Object(_) => ["candidates", "scores", "results", "videos"]
            .iter()
            .find_map(|k| v.get(*k).and_then(Value::as_array))
            .cloned()
            .ok_or_else(|| format!("the object has no \"candidates\" list: {}", excerpt(&v)))?,
        _ => unreachable!("extract_json gives objects and arrays"),
    };
    if items.len() != count {
        return Err(format!(
            "there are {count} candidates, the answer scores {}",
            items.len()
        ));
    }
    let mut scored: Vec<Option<(f64, String)>> = vec![None; count];
    for (position, item) in items.iter().enumerate() {
        let number = ["candidate", "index", "id", "video"]
            .iter()
            .find_map(|k| item.get(*k).and_then(number_of))
            .map(|n| n.round() as i64);
        let slot = match number {
            Some(n) if n >= 1 && n as usize <= count => n as usize - 1,
            Some(n) => return Err(format!("candidate {n} does not exist (1 to {count})")),
            None => position,
        };
        let score = ["score", "rating", "value"]
            .iter()
            .find_map(|k| item.get(*k).and_then(number_of))
            .or_else(|| number_of(item))
            .ok_or_else(|| format!("candidate {} has no score: {}", slot + 1, excerpt(item)))?;
        if !(0.0..=100.0).contains(&score) {
            return Err(format!(
                "candidate {}: the score {score} is outside 0 to 100",
                slot + 1
            ));
        }
        let reason = ["reason", "explanation", "rationale", "why"]
            .iter()
            .find_map(|k| item.get(*k).and_then(Value::as_str))
            .map(|s| s.trim().to_string())
            .filter(|s| !s.is_empty())
            .unwrap_or_else(|| "no reason given".to_string());
        if scored[slot].replace((score, reason)).is_some() {
            return Err(format!("candidate {} is scored twice", slot + 1));
        }
    }
    Ok(scored.into_iter().flatten().collect())
}

/// A number, or a string holding one ("85", "85%", "85/100").
fn number_of(v: &Value) -> Option<f64> {
    match v {
        Value::Number(n) => n.as_f64(),
        Value::String(s) => {
            let s = s.trim();
            let s = s
                .strip_suffix('%')
                .or_else(|| s.strip_suffix("/100"))
                .unwrap_or(s);
            s.trim().parse().ok()
        }
        _ => None,
    }
    .filter(|x: &f64| x.is_finite())
}

/// One of the four verdicts from a model's word for it.
pub fn verdict_word(word: &str) -> Result<VerdictKind, String> {
    let w: String = word
        .to_lowercase()
        .chars()
        .map(|c| if c.is_alphanumeric() { c } else { ' ' })
        .collect();
    let w = w.split_whitespace().collect::<Vec<_>>().join(" ");
    let kind = match w.as_str() {
        "continue" | "proceed" | "next" | "success" | "succeeded" | "successful" | "done"
        | "complete" | "completed" | "ok" | "okay" | "pass" | "passed" | "yes" => {
            VerdictKind::Continue
        }
        "retry" | "try again" | "repeat" | "redo" | "again" | "fail" | "failed" | "failure" => {
            VerdictKind::Retry
        }
        "replan" | "re plan" | "plan again" | "new plan" | "revise" | "revise plan" => {
            VerdictKind::Replan
        }
        "abort" | "stop" | "give up" | "impossible" | "irrecoverable" | "halt" | "cancel" => {
            VerdictKind::Abort
        }
        _ => {
            return Err(format!(
                "unknown verdict \"{word}\": expected continue, retry, replan or abort"
            ))
        }
    };
    Ok(kind)
}

fn parse_lenient(candidate: &str) -> Result<Value, String> {
    match serde_json::from_str::<Value>(candidate) {
        Ok(v) => Ok(v),
        Err(strict) => json5::from_str::<Value>(candidate)
            .or_else(|_| json5::from_str::<Value>(&python_literals(candidate)))
            .map_err(|_| strict.to_string()),
    }
}

/// Candidate spans, most likely first: the whole text, fenced blocks, then
/// each top-level bracketed span. Also says whether a span is cut off.
fn candidates(text: &str) -> (Vec<&str>, bool) {
    let mut out = vec![text.trim()];
    let mut rest = text;
    while let Some(start) = rest.find("```") {
        let after = &rest[start + 3..];
        let Some(end) = after.find("```") else { break };
        let block = &after[..end];
        let block = match block.find('\n') {
            Some(nl) if !block[..nl].trim_start().starts_with(['{', '[']) => &block[nl + 1..],
            _ => block,
        };
        out.push(block.trim());
        rest = &after[end + 3..];
    }
    let mut i = 0;
    while let Some(start) = text[i..].find(['{', '[']).map(|k| i + k) {
        match balanced_end(&text[start..]) {
            Some(len) => {
                out.push(&text[start..start + len]);
                i = start + len;
            }
            None => return (out, true),
        }
    }
    (out, false)
}

/// Each character of `text` with its byte offset and whether it is code
/// (outside a single- or double-quoted string, quotes themselves included).
fn code_chars(text: &str) -> impl Iterator<Item = (usize, char, bool)> + '_ {
    let mut quote: Option<char> = None;
    let mut escaped = false;
    text.char_indices().map(move |(i, c)| match quote {
        Some(q) => {
            if escaped {
                escaped = false;
            } else if c == '\\' {
                escaped = true;
            } else if c == q {
                quote = None;
            }
            (i, c, false)
        }
        None => {
            if c == '"' || c == '\'' {
                quote = Some(c);
            }
            (i, c, true)
        }
    })
}

/// Length of the balanced bracket span starting at `s[0]`, minding strings.
fn balanced_end(s: &str) -> Option<usize> {
    let mut depth = 0usize;
    for (i, c, code) in code_chars(s) {
        match c {
            '{' | '[' if code => depth += 1,
            '}' | ']' if code => {
                depth = depth.checked_sub(1)?;
                if depth == 0 {
                    return Some(i + 1);
                }
            }
            _ => {}
        }
    }
    None
}

/// Typographic quotes to ASCII ones.
fn normalise_quotes(text: &str) -> String {
    text.replace(['\u{201c}', '\u{201d}'], "\"")
        .replace(['\u{2018}', '\u{2019}'], "'")
}

/// Python's `True`, `False`, `None` outside strings to JSON's words.
fn python_literals(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut word = String::new();
    let flush = |word: &mut String, out: &mut String| {
        out.push_str(match word.as_str() {
            "True" => "true",
            "False" => "false",
            "None" => "null",
            w => w,
        });
        word.clear();
    };
    for (_, c, code) in code_chars(text) {
        if code && (c.is_alphanumeric() || c == '_') {
            word.push(c);
            continue;
        }
        flush(&mut word, &mut out);
        out.push(c);
    }
    flush(&mut word, &mut out);
    out
}

/// The first sentence of `text` if it reads as a refusal.
fn refusal(text: &str) -> Option<String> {
    let lower = text.to_lowercase();
    let markers = [
        "i can't",
        "i cannot",
        "i'm sorry",
        "i am sorry",
        "i'm unable",
        "i am unable",
        "i won't",
        "as an ai",
    ];
    markers
        .iter()
        .any(|m| lower.contains(m))
        .then(|| crate::http::excerpt(text))
}

fn excerpt(v: &Value) -> String {
    crate::http::excerpt(&v.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strings_hide_brackets_and_python_words() {
        assert_eq!(balanced_end(r#"{"a": "}", 'b': ['{']} tail"#), Some(22));
        assert_eq!(balanced_end("{\"a\": \"x\\\"}\"} more"), Some(13));
        assert_eq!(balanced_end("{ unclosed"), None);
        assert_eq!(
            python_literals(r#"{"ok": True, "s": "True None", 'n': None}"#),
            r#"{"ok": true, "s": "True None", 'n': null}"#
        );
    }
}
