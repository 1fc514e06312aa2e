//! The deck node table: which FE nodes carry the deck and where they lie along it.
//!
//! A delimited text file (commas; semicolons or tabs are recognised from the header)
//! whose header names at least
//!
//! * a node id column: `node_id`, `node` or `id`;
//! * a chainage column: `chainage_m`, `chainage`, `x_m` or `x` (in that order of
//!   preference, because on a curved or skewed deck `x` may be a global coordinate while
//!   a column called chainage is unambiguous).
//!
//! Names are matched without regard to case; other columns are ignored (the shared
//! sample has `node_id,x_m,y_m,z_m,support` with an often empty `support`). Blank lines
//! and lines starting with `#` are skipped.
//!
//! Rows may come in any order: the table is returned sorted by chainage, because node
//! numbering often does not follow the deck (nodes added later, numbering from the
//! other end) and every reader matches columns to nodes by id, so nothing depends on the
//! file's order. Two nodes at one chainage are an error.

use super::{canonical_id, guess_delimiter, sort_by_chainage, split_fields, DeckNode};
use crate::input::InputError;

/// Accepted names of the id column, in order of preference.
const ID_NAMES: [&str; 3] = ["node_id", "node", "id"];
/// Accepted names of the chainage column, in order of preference.
const CHAINAGE_NAMES: [&str; 4] = ["chainage_m", "chainage", "x_m", "x"];

/// Fewest nodes a deck table may have: fewer cannot describe a deck's deflected shape,
/// and usually mean the wrong file or a wrong delimiter.
const MIN_NODES: usize = 3;

/// Reads a deck node table (see the module documentation for the format) and returns
/// its nodes in increasing chainage.
///
/// Errors name the line: a header without an id or chainage column (quoting the header
/// found), a missing or non-numeric chainage, an empty id, a duplicate id (both lines),
/// two nodes at the same chainage (both lines), fewer than 3 nodes.
pub fn read_node_table(text: &str, file: &str) -> Result<Vec<DeckNode>, InputError> {
    let mut lines = super::Lines::new(text).filter(|(_, l)| {
        let t = l.trim();
        !t.is_empty() && !t.starts_with('#')
    });
    let Some((header_line, header)) = lines.next() else {
        return Err(InputError::in_file(
            file,
            "empty file: expected a header such as node_id,x_m",
        ));
    };
    let delimiter = guess_delimiter(header);
    let names: Vec<String> = split_fields(header, delimiter)
        .map_err(|e| InputError::at_line(file, header_line, format!("header: {e}")))?
        .iter()
        .map(|f| f.trim().to_ascii_lowercase())
        .collect();
    let find = |wanted: &[&str]| {
        wanted
            .iter()
            .find_map(|w| names.iter().position(|n| n == w))
    };
    let header_shown = super::shorten(header.trim());
    let id_col = find(&ID_NAMES).ok_or_else(|| {
        InputError::at_line(
            file,
            header_line,
            format!("no node id column (node_id, node or id) in the header '{header_shown}'"),
        )
    })?;
    let x_col = find(&CHAINAGE_NAMES).ok_or_else(|| {
        InputError::at_line(
            file,
            header_line,
            format!("no chainage column (chainage_m, chainage, x_m or x) in the header '{header_shown}'"),
        )
    })?;

    let mut nodes: Vec<(DeckNode, usize)> = Vec::new();
    let mut seen = std::collections::HashMap::new();
    for (line_no, line) in lines {
        let fields =
            split_fields(line, delimiter).map_err(|e| InputError::at_line(file, line_no, e))?;
        let need = id_col.max(x_col) + 1;
        if fields.len() < need {
            return Err(InputError::at_line(
                file,
                line_no,
                format!(
                    "{} field(s), but the header puts the id in column {} and the chainage in column {}",
                    fields.len(),
                    id_col + 1,
                    x_col + 1
                ),
            ));
        }
        let id = fields[id_col].trim();
        if id.is_empty() {
            return Err(InputError::at_line(
                file,
                line_no,
                format!("empty node id (column '{}')", names[id_col]),
            ));
        }
        let x_text = fields[x_col].trim();
        let chainage_m = match x_text.parse::<f64>() {
            Ok(v) if v.is_finite() => v,
            _ => {
                return Err(InputError::at_line(
                    file,
                    line_no,
                    format!(
                        "node {id}: chainage '{}' (column '{}') is not a finite number",
                        super::shorten(x_text),
                        names[x_col]
                    ),
                ))
            }
        };
        if let Some(first) = seen.insert(canonical_id(id), line_no) {
            return Err(InputError::at_line(
                file,
                line_no,
                format!("node id {id} is already listed at line {first}: ids must be unique"),
            ));
        }
        nodes.push((
            DeckNode {
                id: id.to_owned(),
                chainage_m,
            },
            line_no,
        ));
    }
    if nodes.len() < MIN_NODES {
        return Err(InputError::in_file(
            file,
            format!(
                "{} deck node(s): at least {MIN_NODES} are needed",
                nodes.len()
            ),
        ));
    }
    sort_by_chainage(&mut nodes, file, "line")?;
    Ok(nodes.into_iter().map(|(n, _)| n).collect())
}

/// The named supports of a node table already read by [`read_node_table`]: its
/// `support` column's non-empty entries, as (support name, chainage) by increasing
/// chainage. None when the table has no such column.
pub fn read_supports(text: &str, nodes: &[DeckNode]) -> Option<Vec<(String, f64)>> {
    let mut lines = super::Lines::new(text).filter(|(_, l)| {
        let t = l.trim();
        !t.is_empty() && !t.starts_with('#')
    });
    let (_, header) = lines.next()?;
    let delimiter = guess_delimiter(header);
    let names: Vec<String> = split_fields(header, delimiter)
        .ok()?
        .iter()
        .map(|f| f.trim().to_ascii_lowercase())
        .collect();
    let support_col = names.iter().position(|n| n == "support")?;
    let id_col = ID_NAMES
        .iter()
        .find_map(|w| names.iter().position(|n| n == w))?;
    let chainage: std::collections::HashMap<String, f64> = nodes
        .iter()
        .map(|n| (canonical_id(&n.id), n.chainage_m))
        .collect();
    let mut out: Vec<(String, f64)> = lines
        .filter_map(|(_, line)| {
            let fields = split_fields(line, delimiter).ok()?;
            let name = fields.get(support_col)?.trim();
            let id = fields.get(id_col)?.trim();
            if name.is_empty() {
                return None;
            }
            Some((name.to_owned(), *chainage.get(&canonical_id(id))?))
        })
        .collect();
    out.sort_by(|a, b| a.1.total_cmp(&b.1));
    Some(out)
}

/// Writes a node table that [`read_node_table`] reads: `node,chainage_m` lines.
pub fn write_node_table(nodes: &[DeckNode]) -> String {
    std::iter::once("node,chainage_m\n".to_owned())
        .chain(nodes.iter().map(|n| format!("{},{}\n", n.id, n.chainage_m)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        read_node_table(text, "nodes.csv").unwrap_err().to_string()
    }

    #[test]
    fn reads_the_shared_layout() {
        let t = "node_id,x_m,y_m,z_m,support\n1,0.000,0.000,50.000,edge pier E1\n2,18.750,0.000,50.000,\n3,37.5,0,50\n";
        let n = read_node_table(t, "nodes.csv").unwrap();
        assert_eq!(n.len(), 3);
        assert_eq!(
            n[1],
            DeckNode {
                id: "2".into(),
                chainage_m: 18.75
            }
        );
    }

    #[test]
    fn prefers_chainage_over_x_and_sorts() {
        let t = "# deck\nX;Node;Chainage_m\n5;b;20\n\n9;a;10\n1;c;30\n";
        let n = read_node_table(t, "n.csv").unwrap();
        let ids: Vec<_> = n.iter().map(|n| n.id.as_str()).collect();
        assert_eq!(ids, ["a", "b", "c"]);
        assert_eq!(n[0].chainage_m, 10.0);
        let t = "\u{feff}id\tx\n1\t0\n2\t1\n3\t2\n";
        assert_eq!(read_node_table(t, "n.tsv").unwrap().len(), 3);
        let t = "id,x,support\n1,0,\"pier, north\"\n2,1,\n3,2,\n";
        assert_eq!(read_node_table(t, "n.csv").unwrap().len(), 3);
    }

    #[test]
    fn errors_name_line_and_header() {
        let e = err("name,x_m\n1,0\n");
        assert!(
            e.contains("line 1") && e.contains("node id column") && e.contains("'name,x_m'"),
            "{e}"
        );
        let e = err("node_id,y_m\n1,0\n");
        assert!(
            e.contains("chainage column") && e.contains("'node_id,y_m'"),
            "{e}"
        );
        let e = err("node_id,x_m\n1,0\n2,abc\n3,4\n");
        assert!(
            e.contains("line 3") && e.contains("node 2") && e.contains("'abc'"),
            "{e}"
        );
        let e = err("node_id,x_m\n1,0\n2,inf\n3,4\n");
        assert!(e.contains("line 3") && e.contains("finite"), "{e}");
        let e = err("node_id,x_m\n1,0\n2,1\n01,4\n");
        assert!(
            e.contains("line 4") && e.contains("line 2") && e.contains("unique"),
            "{e}"
        );
        let e = err("node_id,x_m\n1,0\n2,5\n3,5\n");
        assert!(
            e.contains("line 4") && e.contains("line 3") && e.contains("same chainage"),
            "{e}"
        );
        let e = err("node_id,x_m\n1,0\n2,5\n");
        assert!(
            e.contains("2 deck node(s)") && e.contains("at least 3"),
            "{e}"
        );
        let e = err("");
        assert!(e.contains("empty"), "{e}");
        let e = err("x_m,y,node_id\n1,0\n");
        assert!(e.contains("line 2") && e.contains("2 field(s)"), "{e}");
        let e = err("node_id,x_m\n,0\n");
        assert!(e.contains("line 2") && e.contains("empty node id"), "{e}");
        let e = err("node_id,x_m\n\"1,0\n");
        assert!(e.contains("line 2") && e.contains("quoted"), "{e}");
    }
}
