//! Small roxmltree helpers shared by the OpenSim XML readers (`.osim`, ExternalLoads).

use roxmltree::{Document, Node};

/// The element's `name` attribute (empty if none).
pub(crate) fn name_of(n: Node) -> String {
    n.attribute("name").unwrap_or("").to_owned()
}

/// The element children of `n`.
pub(crate) fn children<'a, 'i>(n: Node<'a, 'i>) -> impl Iterator<Item = Node<'a, 'i>> {
    n.children().filter(Node::is_element)
}

/// The first element child of `n` with tag `tag`.
pub(crate) fn child<'a, 'i>(n: Node<'a, 'i>, tag: &str) -> Option<Node<'a, 'i>> {
    children(n).find(|c| c.has_tag_name(tag))
}

/// The element's text, trimmed (empty if none).
pub(crate) fn text_of<'a>(n: Node<'a, '_>) -> &'a str {
    n.text().unwrap_or("").trim()
}

/// The last component of an OpenSim component path (`/bodyset/femur_r` → `femur_r`).
pub(crate) fn last_component(path: &str) -> &str {
    path.trim().trim_end_matches('/').rsplit('/').next().unwrap_or("")
}

/// 1-based line of the element's start in `doc`.
pub(crate) fn line_of(doc: &Document, n: Node) -> u32 {
    doc.text_pos_at(n.range().start).row
}
