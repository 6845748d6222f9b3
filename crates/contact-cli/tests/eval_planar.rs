//! `contactid eval --planar`: Tables 3.8 and 3.7 of the thesis on the planar iiwa, ours beside the thesis's,
//! printed and saved as Markdown and CSV.

mod common;
use common::{contactid, refused, scratch, text};

/// The cells of the Markdown table rows that follow the line starting with `heading`, up to the blank line
/// after the table.
fn table(report: &str, heading: &str) -> Vec<Vec<String>> {
    report
        .lines()
        .skip_while(|l| !l.starts_with(heading))
        .skip(1)
        .skip_while(|l| l.is_empty())
        .take_while(|l| l.starts_with('|'))
        .skip(2)
        .map(|l| {
            l.trim_matches('|')
                .split('|')
                .map(|c| c.trim().to_string())
                .collect()
        })
        .collect()
}

fn number(cell: &str) -> f64 {
    cell.parse()
        .unwrap_or_else(|_| panic!("'{cell}' is not a number"))
}

#[test]
fn eval_planar_prints_tables_3_8_and_3_7_beside_the_thesis_and_the_noise_free_row_is_exact() {
    let dir = scratch("eval-planar");
    let (markdown, csv) = (dir.join("planar.md"), dir.join("planar.csv"));
    let args = [
        "eval",
        "--planar",
        "--cases",
        "300",
        "--markdown",
        text(&markdown),
        "--csv",
        text(&csv),
    ];
    let run = contactid(&args);
    assert!(run.status.success(), "{run:?}");
    let report = String::from_utf8(run.stdout).unwrap();
    assert_eq!(std::fs::read_to_string(&markdown).unwrap(), report);

    let accuracy = table(&report, "Table 3.8");
    let sigmas = ["0.0", "0.1", "0.5", "1.0", "2.0"];
    let labels = ["ours", "ours, intersecting", "thesis"];
    assert_eq!(accuracy.len(), 3 * sigmas.len(), "{report}");
    for (i, row) in accuracy.iter().enumerate() {
        assert_eq!(row.len(), 10, "{row:?}");
        assert_eq!(row[0], sigmas[i / 3], "{row:?}");
        assert_eq!(row[1], labels[i % 3], "{row:?}");
        row[2..6].iter().for_each(|c| assert!(number(c) >= 0.0));
    }
    let exact = &accuracy[0];
    assert_eq!(
        number(&exact[2]),
        300.0,
        "every noise-free case is estimated"
    );
    for cell in &exact[3..6] {
        assert!(number(cell) < 1e-6, "noise-free error {cell}: {report}");
    }
    assert_eq!(number(&exact[6]), 0.0, "noise-free non-intersections");
    assert_eq!(
        number(&exact[9]),
        0.0,
        "noise-free cases without an estimate"
    );
    // The thesis's row at 0.5 N·m (Table 3.8).
    assert_eq!(accuracy[8][3..7], ["2.08", "1.53", "4.63", "0.51"]);
    // Noise makes every error grow from the exact row.
    let noisy = &accuracy[6];
    assert!(number(&noisy[5]) > 0.1, "{noisy:?}");

    let time = table(&report, "Table 3.7");
    assert_eq!(time.len(), sigmas.len() + 2, "{report}");
    for row in &time[..sigmas.len()] {
        let [min, mean, max] = [2, 3, 4].map(|i| number(&row[i]));
        assert!(
            row[1] == "ours" && 0.0 < min && min <= mean && mean <= max,
            "{row:?}"
        );
    }
    assert_eq!(time[5][2..5], ["0.19", "0.21", "0.78"]);

    let csv_text = std::fs::read_to_string(&csv).unwrap();
    let lines: Vec<&str> = csv_text.lines().collect();
    assert_eq!(lines.len(), 1 + sigmas.len());
    let columns = lines[0].split(',').count();
    for (line, sigma) in lines[1..].iter().zip(sigmas) {
        let cells: Vec<f64> = line.split(',').map(number).collect();
        assert_eq!(cells.len(), columns, "{line}");
        assert_eq!(cells[0], sigma.parse::<f64>().unwrap());
        assert_eq!(cells[1], 300.0);
    }
    let exact: Vec<f64> = lines[1].split(',').map(number).collect();
    assert!(exact[2..5].iter().all(|e| *e < 1e-6), "{}", lines[1]);

    // Outputs that exist are kept without --force, and the spatial-only options are refused.
    refused(&contactid(&args), "exists: pass --force");
    refused(
        &contactid(&["eval", "--planar", "--links", "3", "--cases", "10"]),
        "cannot be used with",
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
