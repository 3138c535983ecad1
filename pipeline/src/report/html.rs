//! HTML building blocks of the report: escaping, sections, charts, tables,
//! and the page with its style and the one small script (the part search).

use std::fmt::Write;

/// Escapes text for HTML element content and attribute values.
pub fn esc(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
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

/// An anchor id from free text (part and recording ids).
pub fn anchor(prefix: &str, id: &str) -> String {
    let safe: String = id
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    format!("{prefix}-{safe}-{:08x}", crc(id))
}

/// A short stable hash keeping anchors unique when sanitising merges ids.
fn crc(s: &str) -> u32 {
    s.bytes()
        .fold(2166136261u32, |h, b| (h ^ u32::from(b)).wrapping_mul(16777619))
}

/// A chart with its caption.
pub fn figure(name: &str, caption: &str, svg: &str) -> String {
    format!(
        r#"<figure class="chart" data-chart="{}">{svg}<figcaption>{}</figcaption></figure>"#,
        esc(name),
        esc(caption)
    )
}

/// An SVG written by a stage (plotters output), embedded inline as a chart.
pub fn embedded_svg(name: &str, caption: &str, svg: &str) -> Option<String> {
    let start = svg.find("<svg")?;
    let body = svg[start..].trim_end();
    body.ends_with("</svg>").then(|| {
        let body = body.replacen("<svg", r#"<svg class="chart-svg stage-svg""#, 1);
        figure(name, caption, &body)
    })
}

/// A table of text cells; `numeric` columns are right-aligned. Rows beyond
/// `limit` are left out with a note saying how many.
pub fn table(name: &str, header: &[&str], rows: &[Vec<String>], numeric: &[bool], limit: usize) -> String {
    let mut out = format!(
        r#"<div class="table-wrap"><table data-table="{}"><thead><tr>"#,
        esc(name)
    );
    for h in header {
        let _ = write!(out, "<th>{}</th>", esc(h));
    }
    out.push_str("</tr></thead><tbody>");
    for row in rows.iter().take(limit) {
        out.push_str("<tr>");
        for (k, cell) in row.iter().enumerate() {
            let class = if numeric.get(k).copied().unwrap_or(false) {
                " class=\"num\""
            } else {
                ""
            };
            let _ = write!(out, "<td{class}>{cell}</td>");
        }
        out.push_str("</tr>");
    }
    out.push_str("</tbody></table>");
    if rows.len() > limit {
        let _ = write!(
            out,
            r#"<p class="note">{} more rows not shown.</p>"#,
            rows.len() - limit
        );
    }
    out.push_str("</div>");
    out
}

/// A section of the page; `body` is HTML.
pub fn section(key: &str, title: &str, body: &str) -> String {
    format!(
        r#"<section data-section="{}" id="section-{}"><h2>{}</h2>{body}</section>"#,
        esc(key),
        esc(key),
        esc(title)
    )
}

const STYLE: &str = r#"
body{font:14px/1.4 system-ui,sans-serif;margin:0;color:#222;background:#fafafa}
header{background:#1f3b57;color:#fff;padding:12px 24px}
header h1{margin:0;font-size:20px}
nav{padding:6px 24px;background:#e8eef3;font-size:13px}
nav a{margin-right:14px}
main{padding:8px 24px 40px}
section{background:#fff;border:1px solid #ddd;border-radius:6px;margin:14px 0;padding:8px 16px}
h2{font-size:17px;margin:6px 0 10px}
h3{font-size:15px;margin:14px 0 6px}
.charts{display:flex;flex-wrap:wrap;gap:12px}
figure.chart{margin:0;border:1px solid #eee;padding:4px;flex:1 1 480px;max-width:680px}
figure.chart figcaption{font-size:12px;color:#555;text-align:center}
svg.chart-svg{width:100%;height:auto;display:block}
svg .tick{font-size:10px;fill:#444}
svg .label{font-size:11px;fill:#222}
.table-wrap{overflow-x:auto;margin:6px 0}
table{border-collapse:collapse;font-size:12px}
th,td{border:1px solid #ddd;padding:2px 6px;text-align:left;vertical-align:top}
th{background:#f0f3f6}
td.num{text-align:right;font-variant-numeric:tabular-nums}
.note{color:#666;font-size:12px}
details.part{border-top:1px solid #eee;padding:4px 0}
details.part summary{cursor:pointer;font-weight:600}
input#part-search{padding:4px 8px;width:260px;margin:4px 0}
dl.facts{display:grid;grid-template-columns:max-content auto;gap:2px 14px;font-size:13px}
dl.facts dt{color:#555}
"#;

/// The part search: shows only the part sections whose id contains the text.
const SCRIPT: &str = r#"
(function(){
  var box=document.getElementById('part-search');
  if(!box){return;}
  box.addEventListener('input',function(){
    var q=box.value.trim().toLowerCase();
    var parts=document.querySelectorAll('details.part');
    var shown=0;
    for(var i=0;i<parts.length;i++){
      var hit=parts[i].getAttribute('data-part').toLowerCase().indexOf(q)>=0;
      parts[i].style.display=hit?'':'none';
      if(hit){shown++;}
    }
    document.getElementById('part-search-count').textContent=shown+' shown';
  });
})();
"#;

/// The whole page.
pub fn page(title: &str, nav: &[(String, String)], sections: &[String]) -> String {
    let mut out = String::new();
    let _ = write!(
        out,
        r#"<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><meta name="viewport" content="width=device-width, initial-scale=1"><title>{}</title><style>{STYLE}</style></head><body><header><h1>{}</h1></header><nav>"#,
        esc(title),
        esc(title)
    );
    for (key, label) in nav {
        let _ = write!(out, r##"<a href="#section-{}">{}</a>"##, esc(key), esc(label));
    }
    out.push_str("</nav><main>");
    for s in sections {
        out.push_str(s);
    }
    let _ = writeln!(out, "</main><script>{SCRIPT}</script></body></html>");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup() {
        assert_eq!(esc(r#"<a href="x">&'"#), "&lt;a href=&quot;x&quot;&gt;&amp;&#39;");
    }

    #[test]
    fn anchors_stay_distinct_after_sanitising() {
        assert_ne!(anchor("part", "a/b"), anchor("part", "a_b"));
        assert!(anchor("part", "a b").starts_with("part-a_b-"));
    }

    #[test]
    fn embeds_only_complete_svg() {
        assert!(embedded_svg("s", "c", "<?xml version=\"1.0\"?><svg width=\"1\"></svg>").is_some());
        assert!(embedded_svg("s", "c", "<svg width=\"1\">").is_none());
    }
}
