//! The URDF pre-pass (issue #27), the only user of **quick-xml**: one pass over the
//! document's events, before urdf-rs parses it, that
//!
//! - drops every element and attribute whose name has a namespace prefix
//!   (`drake:acceleration="2.5"`, `<drake:joint ...>`, `xmlns:drake`), with its
//!   subtree: urdfdom reads URDF with TinyXML, which knows no namespaces, so for it
//!   `drake:joint` is simply another element than `joint` and `drake:acceleration`
//!   another attribute than any it reads, and it ignores both; urdf-rs's XML parsers
//!   are namespace-aware and refuse a prefix no `xmlns:` declares (and would read
//!   `<drake:joint>` as a `<joint>` once it is declared). Without prefixes the two
//!   read the same document;
//! - collects the `<transmission>` elements (urdf-rs does not keep them): each one's
//!   `<joint name>` children and the text of every `<mechanicalReduction>` in it, in
//!   both the ROS 1 `transmission_interface` form (the reduction inside
//!   `<actuator>`) and the older `pr2_mechanism_model` form (directly inside).
//!
//! The events are written back as they came (text, CDATA, comments and attribute
//! values stay escaped as in the input), so the document urdf-rs reads differs from
//! the one given only by what was dropped.

use quick_xml::events::{BytesStart, Event};

/// A `<transmission>` as the document states it.
#[derive(Debug, Clone, PartialEq)]
pub struct Transmission {
    pub name: String,
    /// The `name` of each `<joint>` child.
    pub joints: Vec<String>,
    /// The text of each `<mechanicalReduction>` inside it, trimmed.
    pub reductions: Vec<String>,
}

/// What the pre-pass made of a document.
#[derive(Debug, Clone, PartialEq)]
pub struct Prepass {
    /// The document without prefixed elements and attributes.
    pub text: String,
    /// The prefixes of what was dropped, sorted, each once (for a note).
    pub dropped_prefixes: Vec<String>,
    /// How many elements and attributes were dropped.
    pub dropped: usize,
    pub transmissions: Vec<Transmission>,
    /// The joints (of `<robot>`) that have a `<limit>` element.
    pub joints_with_limit: std::collections::HashSet<String>,
    /// The first sign that this is a xacro source rather than a URDF (an element or
    /// attribute of the `xacro` prefix), if any.
    pub xacro: Option<String>,
}

/// The prefix of a qualified name (`drake` of `drake:joint`), if it has one.
fn prefix(name: &[u8]) -> Option<&[u8]> {
    name.iter().position(|b| *b == b':').map(|i| &name[..i])
}

/// A start tag without its prefixed attributes (`None`: it had none, keep it as is).
fn without_prefixed_attributes<'a>(
    e: &BytesStart<'a>,
    dropped: &mut Vec<Vec<u8>>,
) -> Result<Option<BytesStart<'static>>, String> {
    let mut keep = Vec::new();
    let mut any = false;
    for a in e.attributes().with_checks(true) {
        let a = a.map_err(|err| format!("a malformed attribute: {err}"))?;
        match prefix(a.key.as_ref()) {
            Some(p) => {
                dropped.push(p.to_vec());
                any = true;
            }
            None => keep.push((a.key.as_ref().to_vec(), a.value.to_vec())),
        }
    }
    if !any {
        return Ok(None);
    }
    let mut out = BytesStart::new(String::from_utf8_lossy(e.name().as_ref()).into_owned());
    for (k, v) in &keep {
        out.push_attribute((k.as_slice(), v.as_slice()));
    }
    Ok(Some(out))
}

/// The value of attribute `key` of a start tag, unescaped.
fn attribute(e: &BytesStart<'_>, key: &[u8]) -> Option<String> {
    e.attributes()
        .flatten()
        .find(|a| a.key.as_ref() == key)
        .and_then(|a| a.unescape_value().ok().map(|v| v.into_owned()))
}

/// Runs the pre-pass (module doc). Errors are the XML reader's, with the byte
/// offset; the text has passed `screen` (size, depth, no DOCTYPE).
pub fn prepass(text: &str) -> Result<Prepass, String> {
    let mut reader = quick_xml::Reader::from_str(text);
    let mut writer = quick_xml::Writer::new(Vec::with_capacity(text.len()));
    let mut dropped_prefixes: Vec<Vec<u8>> = Vec::new();
    let mut dropped = 0usize;
    // Depth inside a dropped element (0: not in one).
    let mut skipping = 0usize;
    // The element names from the root down (undropped ones only).
    let mut stack: Vec<Vec<u8>> = Vec::new();
    let mut transmissions: Vec<Transmission> = Vec::new();
    let mut joints_with_limit = std::collections::HashSet::new();
    let mut xacro: Option<String> = None;
    // The `name` of the robot-level <joint> being read.
    let mut joint: Option<String> = None;
    // The text of the <mechanicalReduction> being read.
    let mut reduction: Option<String> = None;
    loop {
        let event = reader
            .read_event()
            .map_err(|e| format!("{e} (at byte {})", reader.error_position()))?;
        if skipping > 0 {
            match event {
                Event::Start(_) => skipping += 1,
                Event::End(_) => skipping -= 1,
                Event::Eof => break,
                _ => {}
            }
            continue;
        }
        let in_transmission = stack.len() >= 2
            && stack
                .get(1)
                .is_some_and(|n| n.as_slice() == b"transmission")
            && stack.first().is_some_and(|n| n.as_slice() == b"robot");
        match &event {
            Event::Start(e) | Event::Empty(e) => {
                if xacro.is_none() && prefix(e.name().as_ref()) == Some(b"xacro") {
                    xacro = Some(format!("<{}>", String::from_utf8_lossy(e.name().as_ref())));
                }
                if let Some(p) = prefix(e.name().as_ref()) {
                    dropped_prefixes.push(p.to_vec());
                    dropped += 1;
                    if matches!(event, Event::Start(_)) {
                        skipping = 1;
                    }
                    continue;
                }
                let name = e.name().as_ref().to_vec();
                if stack.len() == 1 && name == b"joint" {
                    joint = attribute(e, b"name");
                }
                if stack.len() == 2
                    && name == b"limit"
                    && stack.get(1).is_some_and(|n| n.as_slice() == b"joint")
                    && let Some(j) = &joint
                {
                    joints_with_limit.insert(j.clone());
                }
                if stack.len() == 1 && name == b"transmission" {
                    transmissions.push(Transmission {
                        name: attribute(e, b"name").unwrap_or_default(),
                        joints: Vec::new(),
                        reductions: Vec::new(),
                    });
                }
                if in_transmission {
                    if name == b"joint"
                        && stack.len() == 2
                        && let (Some(t), Some(n)) =
                            (transmissions.last_mut(), attribute(e, b"name"))
                    {
                        t.joints.push(n);
                    }
                    if name == b"mechanicalReduction" {
                        if matches!(event, Event::Empty(_)) {
                            if let Some(t) = transmissions.last_mut() {
                                t.reductions.push(String::new());
                            }
                        } else {
                            reduction = Some(String::new());
                        }
                    }
                }
                let mut lost = Vec::new();
                let rewritten = without_prefixed_attributes(e, &mut lost)?;
                if xacro.is_none() && lost.iter().any(|p| p.as_slice() == b"xacro") {
                    xacro = Some(format!(
                        "a xacro: attribute on <{}>",
                        String::from_utf8_lossy(&name)
                    ));
                }
                dropped += lost.len();
                dropped_prefixes.extend(lost);
                let written = match (rewritten, &event) {
                    (Some(start), Event::Start(_)) => writer.write_event(Event::Start(start)),
                    (Some(start), _) => writer.write_event(Event::Empty(start)),
                    (None, _) => writer.write_event(event.borrow()),
                };
                written.map_err(|e| e.to_string())?;
                if matches!(event, Event::Start(_)) {
                    stack.push(name);
                }
                continue;
            }
            Event::End(e) => {
                if e.name().as_ref() == b"mechanicalReduction"
                    && let Some(r) = reduction.take()
                    && let Some(t) = transmissions.last_mut()
                {
                    t.reductions.push(r.trim().to_string());
                }
                stack.pop();
            }
            Event::Text(t) => {
                if let Some(r) = reduction.as_mut() {
                    r.push_str(&t.decode().map_err(|e| e.to_string())?);
                }
            }
            Event::GeneralRef(g) => {
                if let Some(r) = reduction.as_mut() {
                    r.push('&');
                    r.push_str(&String::from_utf8_lossy(g.as_ref()));
                    r.push(';');
                }
            }
            Event::Eof => break,
            _ => {}
        }
        writer
            .write_event(event.borrow())
            .map_err(|e| e.to_string())?;
    }
    dropped_prefixes.sort();
    dropped_prefixes.dedup();
    Ok(Prepass {
        text: String::from_utf8(writer.into_inner()).map_err(|e| e.to_string())?,
        dropped_prefixes: dropped_prefixes
            .into_iter()
            .map(|p| String::from_utf8_lossy(&p).into_owned())
            .collect(),
        dropped,
        transmissions,
        joints_with_limit,
        xacro,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefixed_attributes_and_elements_are_dropped_and_the_rest_kept_as_written() {
        let text = r#"<?xml version="1.0"?>
<!-- a comment -->
<robot name="r" xmlns:drake="http://drake.mit.edu">
  <link name="a"><inertial><mass value="1" drake:note="x"/></inertial></link>
  <drake:joint name="j" type="planar"><parent link="a"/></drake:joint>
  <joint name="k" type="fixed"><limit drake:acceleration="2.5" effort="1 &amp; 2"/></joint>
</robot>"#;
        let p = prepass(text).expect("parses");
        assert!(!p.text.contains("drake"), "{}", p.text);
        assert!(p.text.contains(r#"<mass value="1"/>"#), "{}", p.text);
        assert!(p.text.contains(r#"effort="1 &amp; 2""#), "{}", p.text);
        assert!(p.text.contains("<!-- a comment -->"));
        assert!(p.text.contains(r#"<joint name="k" type="fixed">"#));
        assert_eq!(p.dropped_prefixes, ["drake", "xmlns"]);
        assert_eq!(p.dropped, 4);
    }

    #[test]
    fn transmissions_are_read_in_both_forms() {
        let text = r#"<robot name="r">
  <transmission name="t1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="j1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="m1"><mechanicalReduction> 160 </mechanicalReduction></actuator>
  </transmission>
  <transmission name="t2" type="pr2_mechanism_model/SimpleTransmission">
    <actuator name="m2"/><joint name="j2"/><mechanicalReduction>reduction</mechanicalReduction>
  </transmission>
  <link name="a"/>
</robot>"#;
        let p = prepass(text).expect("parses");
        assert_eq!(
            p.transmissions,
            [
                Transmission {
                    name: "t1".into(),
                    joints: vec!["j1".into()],
                    reductions: vec!["160".into()],
                },
                Transmission {
                    name: "t2".into(),
                    joints: vec!["j2".into()],
                    reductions: vec!["reduction".into()],
                },
            ]
        );
        assert_eq!(p.dropped, 0);
    }

    #[test]
    fn a_malformed_document_is_an_error() {
        assert!(prepass("<robot><link></robot>").is_err());
        assert!(prepass(r#"<robot><link name="a" name="b"/></robot>"#).is_err());
    }
}
