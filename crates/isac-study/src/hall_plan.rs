//! A floor-plan file (`channel.hall_plan`, docs/hall.md): the machines of a hall as CSV rows
//! `x_min,y_min,x_max,y_max,height` in metres, one box per row; a header row and lines starting
//! with `#` are skipped. The front ends read it into `channel.machines` (the library does no
//! I/O); the boxes are then checked against the hall by the scenario's validation.

use crate::{Result, bail};
use isac::scenario::Scenario;

/// The rows of a floor-plan text (`origin` names it in errors).
pub fn parse_plan(text: &str, origin: &str) -> Result<Vec<[f64; 5]>> {
    let mut rows = Vec::new();
    let mut first = true;
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let header_allowed = std::mem::replace(&mut first, false);
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        let numbers: std::result::Result<Vec<f64>, _> = cells.iter().map(|c| c.parse::<f64>()).collect();
        match numbers {
            Ok(v) if v.len() == 5 => rows.push([v[0], v[1], v[2], v[3], v[4]]),
            Ok(v) => bail!(
                "invalid parameter `channel.hall_plan` = {origin}: line {}: {} values, expected 5 \
                 (x_min,y_min,x_max,y_max,height)",
                i + 1,
                v.len()
            ),
            // a header
            // a header: the first line that is not a comment
            Err(_) if header_allowed && cells.iter().any(|c| c.parse::<f64>().is_err() && !c.is_empty()) => {}
            Err(e) => bail!("invalid parameter `channel.hall_plan` = {origin}: line {}: {e}", i + 1),
        }
    }
    Ok(rows)
}

/// Reads the file `channel.hall_plan` names into `channel.machines` (when no machines are
/// given inline).
pub fn load_plan(scenario: &mut Scenario) -> Result<()> {
    let Some(path) = scenario.channel.hall_plan.clone() else { return Ok(()) };
    if !scenario.channel.machines.is_empty() {
        bail!(
            "invalid parameter `channel.hall_plan` = {path}: give the machines in a file or in channel.machines, not both"
        );
    }
    let text = std::fs::read_to_string(&path).map_err(|e| {
        crate::Error::bad_input(format!(
            "invalid parameter `channel.hall_plan` = {path}: cannot read the file: {e}"
        ))
    })?;
    scenario.channel.machines = parse_plan(&text, &path)?;
    if scenario.channel.hall_layout == isac::params::HallLayout::Stochastic {
        scenario.channel.hall_layout = isac::params::HallLayout::Plan;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plans_parse_with_a_header_and_comments_and_refuse_short_rows() {
        let rows =
            parse_plan("x_min,y_min,x_max,y_max,height\n# a press\n1,2,3,4,5\n 10, 20, 30, 40, 2.5 \n", "p")
                .unwrap();
        assert_eq!(rows, vec![[1.0, 2.0, 3.0, 4.0, 5.0], [10.0, 20.0, 30.0, 40.0, 2.5]]);
        let e = parse_plan("1,2,3,4\n", "p").unwrap_err().to_string();
        assert!(e.contains("channel.hall_plan") && e.contains("4 values"), "{e}");
        let e = parse_plan("1,2,3,4,5\n1,2,x,4,5\n", "p").unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
        // a header after comments is still a header; a second one is an error
        let rows = parse_plan("# a hall\n\nx_min,y_min,x_max,y_max,height\n1,2,3,4,5\n", "p").unwrap();
        assert_eq!(rows, vec![[1.0, 2.0, 3.0, 4.0, 5.0]]);
        let e = parse_plan("x,y,x,y,h\nx,y,x,y,h\n", "p").unwrap_err().to_string();
        assert!(e.contains("line 2"), "{e}");
    }
}
