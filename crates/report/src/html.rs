//! Small HTML helpers: escaping, data URIs, and the page shell with its
//! style and the media self-check used by the browser test.

use base64::Engine;

/// Text made safe for HTML content and attribute values.
pub fn esc(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// A `data:` URI of `bytes`.
pub fn data_uri(mime: &str, bytes: &[u8]) -> String {
    format!(
        "data:{mime};base64,{}",
        base64::engine::general_purpose::STANDARD.encode(bytes)
    )
}

/// A whole page: `title`, then `body`. Opens from disk with no network.
pub fn page(title: &str, body: &str) -> String {
    format!(
        "<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n<title>{}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n{body}\n<pre id=\"selftest\" hidden></pre>\n<script>{SELF_TEST}</script>\n</body>\n</html>\n",
        esc(title)
    )
}

const STYLE: &str = r#"
body { font: 15px/1.45 system-ui, -apple-system, "Segoe UI", sans-serif; margin: 0 auto; max-width: 1180px; padding: 18px 24px 60px; color: #1d2330; background: #fbfbfd; }
h1 { font-size: 24px; margin: 8px 0 4px; } h2 { font-size: 19px; margin: 28px 0 8px; border-bottom: 1px solid #d9dce3; padding-bottom: 4px; }
h3 { font-size: 16px; margin: 0 0 8px; } .muted { color: #667; } code, pre { font: 13px/1.4 ui-monospace, Menlo, Consolas, monospace; }
pre { white-space: pre-wrap; background: #f1f3f7; padding: 8px 10px; border-radius: 6px; margin: 6px 0; }
table { border-collapse: collapse; margin: 6px 0 12px; } td, th { border: 1px solid #d9dce3; padding: 3px 8px; text-align: left; font-size: 14px; } th { background: #eef0f5; }
.badge { display: inline-block; padding: 1px 9px; border-radius: 10px; color: #fff; font-weight: 600; font-size: 13px; }
.continue, .success { background: #2e8b57; } .retry { background: #d98a00; } .replan { background: #3a6fd8; } .abort, .failure, .error { background: #c0392b; } .cancelled { background: #777; }
.step { background: #fff; border: 1px solid #d9dce3; border-radius: 8px; padding: 12px 14px; margin: 12px 0; }
.row { display: flex; flex-wrap: wrap; gap: 12px; align-items: flex-start; } .row figure { margin: 0; } figcaption { font-size: 13px; color: #556; }
video, .frame { width: 340px; max-width: 100%; border-radius: 4px; background: #000; display: block; }
.plots { display: grid; grid-template-columns: repeat(auto-fill, minmax(270px, 1fr)); gap: 4px 10px; } .plots svg { width: 100%; height: auto; }
.timeline svg { width: 100%; height: auto; } ul { margin: 4px 0; padding-left: 20px; } .kv td:first-child { color: #556; }
"#;

/// With `#selftest` in the address, checks that every video loads and
/// plays and lists the page's sections, then writes the findings as JSON
/// into `#selftest` (read by the headless-browser test).
const SELF_TEST: &str = r#"
(function () {
  if (location.hash !== '#selftest') return;
  const out = document.getElementById('selftest');
  const videos = Array.from(document.querySelectorAll('video'));
  const results = videos.map((v, i) => ({ index: i, id: v.id, duration: null, error: null, played: false }));
  const sections = Array.from(document.querySelectorAll('[data-section]')).map(s => s.getAttribute('data-section'));
  let written = false;
  const write = () => { if (written) return; written = true; out.textContent = JSON.stringify({ sections: sections, videos: results }); out.hidden = false; };
  const done = () => results.every(r => r.error !== null || r.played);
  videos.forEach((v, i) => {
    const r = results[i];
    v.muted = true;
    v.addEventListener('loadedmetadata', () => { r.duration = v.duration; v.play().catch(e => { r.error = 'play: ' + e; if (done()) write(); }); });
    v.addEventListener('timeupdate', () => { if (v.currentTime > 0 && !r.played) { r.played = true; if (done()) write(); } });
    v.addEventListener('error', () => { r.error = 'media error ' + (v.error ? v.error.code : '?'); if (done()) write(); });
    v.load();
  });
  if (videos.length === 0) write();
  setTimeout(write, 20000);
})();
"#;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup_and_quotes() {
        assert_eq!(
            esc("<a href=\"x\">&'"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;"
        );
        assert_eq!(data_uri("text/plain", b"hi"), "data:text/plain;base64,aGk=");
        let p = page("a <b>", "<p>x</p>");
        assert!(p.contains("<title>a &lt;b&gt;</title>") && p.contains("<p>x</p>"));
    }
}
