//! The XML of a VTK file, as far as `.vti` needs it: elements with their
//! attributes, parents, and the byte span of the text directly inside them.
//!
//! Hand-written rather than an XML crate's, because a `.vti` is not an XML
//! document once it has appended raw data: the bytes after
//! `<AppendedData encoding="raw">` and its `_` are binary. The caller hands
//! over the text before that point, and this tokenizer reads elements,
//! attributes (with the five predefined entities and numeric references),
//! comments, processing instructions and CDATA-free text; elements still open
//! at the end of the text are fine (the file's `<VTKFile>` is). What VTK
//! writes is this small subset; anything else is an error naming the byte.

use std::ops::Range;

/// One element.
#[derive(Debug)]
pub(super) struct Element {
    pub name: String,
    pub attrs: Vec<(String, String)>,
    pub parent: Option<usize>,
    /// Where the text directly inside it lies: from the end of its last
    /// child (or of its start tag) to its end tag (or the end of the text).
    pub text: Range<usize>,
}

impl Element {
    pub fn attr(&self, name: &str) -> Option<&str> {
        self.attrs.iter().find(|(k, _)| k == name).map(|(_, v)| v.as_str())
    }
}

/// The elements of `text` in document order.
pub(super) fn parse(text: &str) -> Result<Vec<Element>, String> {
    let b = text.as_bytes();
    let mut out: Vec<Element> = Vec::new();
    let mut open: Vec<usize> = Vec::new();
    let mut pos = 0;
    while let Some(lt) = memchr(b'<', &b[pos..]).map(|i| pos + i) {
        let rest = &text[lt..];
        pos = if rest.starts_with("<!--") {
            skip_past(text, lt, "-->", "comment")?
        } else if rest.starts_with("<?") || rest.starts_with("<!") {
            skip_past(text, lt, ">", "declaration")?
        } else if let Some(close) = rest.strip_prefix("</") {
            let end = lt + 2 + close.find('>').ok_or_else(|| format!("unclosed end tag at byte {lt}"))?;
            let name = text[lt + 2..end].trim();
            let Some(top) = open.pop() else {
                return Err(format!("end tag </{name}> at byte {lt} closes nothing"));
            };
            if out[top].name != name {
                return Err(format!("end tag </{name}> at byte {lt} closes <{}>", out[top].name));
            }
            out[top].text.end = lt;
            if let Some(&p) = open.last() {
                out[p].text.start = end + 1;
            }
            end + 1
        } else {
            let (e, end, empty) = start_tag(text, lt, open.last().copied())?;
            let index = out.len();
            out.push(e);
            if empty {
                if let Some(&p) = open.last() {
                    out[p].text.start = end;
                }
            } else {
                out[index].text = end..text.len();
                open.push(index);
            }
            end
        };
    }
    Ok(out)
}

fn memchr(c: u8, b: &[u8]) -> Option<usize> {
    b.iter().position(|&x| x == c)
}

fn skip_past(text: &str, from: usize, end: &str, what: &str) -> Result<usize, String> {
    text[from..]
        .find(end)
        .map(|i| from + i + end.len())
        .ok_or_else(|| format!("unclosed {what} at byte {from}"))
}

/// Parses the start tag at `lt`; returns it, the byte after its `>`, and
/// whether it was empty (`/>`).
fn start_tag(text: &str, lt: usize, parent: Option<usize>) -> Result<(Element, usize, bool), String> {
    let b = text.as_bytes();
    let name_end = text[lt + 1..]
        .find(|c: char| c.is_ascii_whitespace() || c == '>' || c == '/')
        .map(|i| lt + 1 + i)
        .ok_or_else(|| format!("unclosed tag at byte {lt}"))?;
    let name = &text[lt + 1..name_end];
    if name.is_empty() {
        return Err(format!("a '<' without an element name at byte {lt}"));
    }
    let mut attrs = Vec::new();
    let mut i = name_end;
    loop {
        while i < b.len() && b[i].is_ascii_whitespace() {
            i += 1;
        }
        match b.get(i) {
            None => return Err(format!("unclosed tag <{name}> at byte {lt}")),
            Some(b'>') => return Ok((element(name, attrs, parent), i + 1, false)),
            Some(b'/') if b.get(i + 1) == Some(&b'>') => return Ok((element(name, attrs, parent), i + 2, true)),
            _ => {}
        }
        let eq = text[i..]
            .find('=')
            .map(|e| i + e)
            .ok_or_else(|| format!("attribute without '=' in <{name}> at byte {i}"))?;
        let key = text[i..eq].trim();
        let mut q = eq + 1;
        while q < b.len() && b[q].is_ascii_whitespace() {
            q += 1;
        }
        let quote = *b
            .get(q)
            .filter(|c| **c == b'"' || **c == b'\'')
            .ok_or_else(|| format!("attribute {key} of <{name}> is not quoted (byte {q})"))?;
        let close = memchr(quote, &b[q + 1..])
            .map(|e| q + 1 + e)
            .ok_or_else(|| format!("attribute {key} of <{name}> is not closed"))?;
        attrs.push((
            key.to_string(),
            unescape(&text[q + 1..close]).map_err(|e| format!("attribute {key} of <{name}>: {e}"))?,
        ));
        i = close + 1;
    }
}

fn element(name: &str, attrs: Vec<(String, String)>, parent: Option<usize>) -> Element {
    Element {
        name: name.to_string(),
        attrs,
        parent,
        text: 0..0,
    }
}

/// Replaces `&lt;` `&gt;` `&amp;` `&quot;` `&apos;` and `&#N;` / `&#xN;`.
fn unescape(s: &str) -> Result<String, String> {
    if !s.contains('&') {
        return Ok(s.to_string());
    }
    let mut out = String::with_capacity(s.len());
    let mut rest = s;
    while let Some(amp) = rest.find('&') {
        out.push_str(&rest[..amp]);
        let semi = rest[amp..].find(';').ok_or_else(|| format!("unterminated entity in {s:?}"))?;
        let entity = &rest[amp + 1..amp + semi];
        let c = match entity {
            "lt" => '<',
            "gt" => '>',
            "amp" => '&',
            "quot" => '"',
            "apos" => '\'',
            _ => {
                let code = match entity.strip_prefix("#x").or_else(|| entity.strip_prefix("#X")) {
                    Some(hex) => u32::from_str_radix(hex, 16).ok(),
                    None => entity.strip_prefix('#').and_then(|d| d.parse().ok()),
                };
                code.and_then(char::from_u32).ok_or_else(|| format!("unknown entity &{entity};"))?
            }
        };
        out.push(c);
        rest = &rest[amp + semi + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elements_attributes_and_text_spans() {
        let t = "<?xml version=\"1.0\"?>\n<!-- c > -->\n<A x=\"1\" y='a &amp; b&#65;'>\n <B/>\n <C k=\"v\">  12 3 </C>tail</A>";
        let e = parse(t).unwrap();
        assert_eq!(e.iter().map(|e| e.name.as_str()).collect::<Vec<_>>(), ["A", "B", "C"]);
        assert_eq!(e[0].attr("y"), Some("a & bA"));
        assert_eq!(e[2].parent, Some(0));
        assert_eq!(&t[e[2].text.clone()], "  12 3 ");
        assert_eq!(&t[e[0].text.clone()], "tail");
        // Still open at the end of the text: its span runs to the end.
        let open = parse("<V a=\"1\"><I>x</I> y").unwrap();
        assert_eq!(&"<V a=\"1\"><I>x</I> y"[open[0].text.clone()], " y");
    }

    #[test]
    fn malformed_xml_is_an_error() {
        for bad in [
            "<A></B>",
            "</A>",
            "<A x=1>",
            "<A x=\"1>",
            "<A",
            "<!-- x",
            "< >",
            "<A x>",
            "<A x=\"&bogus;\">",
        ] {
            assert!(parse(bad).is_err(), "{bad}");
        }
    }
}
