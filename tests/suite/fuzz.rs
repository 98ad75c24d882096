//! Mutation fuzzing in process: 10^4 inputs made from small scene, sweep and refine files (their
//! numbers set to extremes, lines deleted or moved, the text cut short) go through the parsers
//! and validators that the commands call (`SceneFile::into_run` and the initial placement,
//! `plan::plan_text` with the claims' check, `refine::refine_text`). None may panic, and every
//! refusal must say what it refuses. The long run, over the shipped files and through the
//! commands with a time limit, is `scripts/fuzz-inputs.py` (docs/INPUT.md).

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use sweep::config::SceneFile;

use crate::SMALL_VIBRATED_SCENE;

const EXTREMES: [&str; 16] = [
    "0",
    "-1",
    "1e300",
    "-1e300",
    "1e-300",
    "4294967296",
    "18446744073709551615",
    "1e8",
    "1e6",
    "nan",
    "inf",
    "-inf",
    "0.5",
    "2",
    "1e20",
    "-0.0",
];

/// One mutation of `text`: up to three numbers set to extremes, a line deleted or moved, or the
/// text cut short.
fn mutate(text: &str, rng: &mut ChaCha8Rng) -> String {
    let numbers = |t: &str| -> Vec<(usize, usize)> {
        let b = t.as_bytes();
        let mut out = Vec::new();
        let mut i = 0;
        while i < b.len() {
            let starts = b[i].is_ascii_digit() && (i == 0 || !b[i - 1].is_ascii_alphanumeric());
            if starts {
                let mut j = i;
                while j < b.len() && (b[j].is_ascii_digit() || b"._eE+-".contains(&b[j])) {
                    j += 1;
                }
                out.push((i, j));
                i = j;
            } else {
                i += 1;
            }
        }
        out
    };
    let mut text = text.to_string();
    let op: f64 = rng.gen();
    if op < 0.6 {
        for _ in 0..rng.gen_range(1..=3) {
            let found = numbers(&text);
            if found.is_empty() {
                break;
            }
            let (a, b) = found[rng.gen_range(0..found.len())];
            let x = EXTREMES[rng.gen_range(0..EXTREMES.len())];
            text.replace_range(a..b, x);
        }
        return text;
    }
    let mut lines: Vec<&str> = text.lines().collect();
    if op < 0.8 {
        lines.remove(rng.gen_range(0..lines.len()));
    } else if op < 0.9 {
        let l = lines.remove(rng.gen_range(0..lines.len()));
        lines.insert(rng.gen_range(0..=lines.len()), l);
    } else {
        let mut cut = rng.gen_range(0..text.len());
        while !text.is_char_boundary(cut) {
            cut -= 1;
        }
        return text[..cut].to_string();
    }
    lines.join("\n")
}

/// The three kinds of file a command reads, each small enough that a valid one is checked in
/// well under a millisecond.
fn bases() -> [(&'static str, String); 3] {
    let sweep = format!(
        "{SMALL_VIBRATED_SCENE}\n[sweep]\nname = \"f\"\nseeds = [1, 2]\n[grid]\nR = [0.5, 5.0]\n\
         [[claim]]\nid = \"c\"\nfigure = \"2\"\nstatement = \"s\"\nquote = \"a single roll appears \
         at $R=32$\"\nsource = \"project\"\nmeasure = {{ kind = \"rolls\", point = {{ at = {{ R = \
         0.5 }} }} }}\nexpect = {{ equals = 1 }}\n"
    );
    let refine = format!(
        "{SMALL_VIBRATED_SCENE}\n[refine]\nname = \"f\"\nparameter = \"R\"\nbracket = [0.5, 20.0]\n\
         log = true\ntransition = \"onset\"\nci = 0.2\nmax_jobs = 30\nparallel = 2\nseeds = [1, 2, 3]\n"
    );
    [
        ("scene", SMALL_VIBRATED_SCENE.to_string()),
        ("sweep", sweep),
        ("refine", refine),
    ]
}

/// What an input gives: Ok, or the refusal's message.
fn check(kind: &str, text: &str) -> Result<(), String> {
    let path = Path::new("fuzz.toml");
    match kind {
        "scene" => {
            let run = SceneFile::parse(text)
                .map_err(|e| e.to_string())?
                .into_run()
                .map_err(|e| e.to_string())?;
            // Placement is what a run does first; a large scene is left to the long fuzzer.
            if run.scene.n() <= 10_000 {
                sweep::engine::initial_state(&run.scene, run.seed, run.temperature)
                    .map_err(|e| e.to_string())?;
            }
            Ok(())
        }
        "sweep" => {
            let plan = sweep::plan::plan_text(text, path).map_err(|e| e.to_string())?;
            sweep::reproduce::claims::parse(&plan).map_err(|e| e.to_string())?;
            Ok(())
        }
        _ => sweep::refine::refine_text(text, path)
            .map(|_| ())
            .map_err(|e| e.to_string()),
    }
}

#[test]
fn ten_thousand_mutated_inputs_give_no_panic_and_every_refusal_says_why() {
    let bases = bases();
    // Every base is valid as written: each mutation is one step from an accepted file.
    for (kind, base) in &bases {
        check(kind, base).unwrap_or_else(|e| panic!("the {kind} base is refused: {e}"));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(20261224);
    let (mut accepted, mut refused) = (0, 0);
    let mut failures = Vec::new();
    for _ in 0..10_000 {
        let (kind, base) = &bases[rng.gen_range(0..bases.len())];
        let text = mutate(base, &mut rng);
        match catch_unwind(AssertUnwindSafe(|| check(kind, &text))) {
            Ok(Ok(())) => accepted += 1,
            Ok(Err(msg)) if msg.trim().len() >= 10 => refused += 1,
            Ok(Err(msg)) => failures.push(format!(
                "{kind}: refused without a reason ({msg:?}):\n{text}"
            )),
            Err(_) => failures.push(format!("{kind}: panicked on:\n{text}")),
        }
    }
    assert!(
        failures.is_empty(),
        "{} of 10000 inputs failed; the first:\n{}",
        failures.len(),
        failures[0]
    );
    // Both outcomes occur: the mutations are neither all harmless nor all fatal.
    assert!(
        accepted > 500 && refused > 500,
        "{accepted} accepted, {refused} refused"
    );
    eprintln!("fuzz: 10000 inputs, {accepted} accepted, {refused} refused with a reason");
}

/// The mutator changes its input, and is deterministic for a seed.
#[test]
fn the_mutator_mutates_and_repeats_itself() {
    let base = SMALL_VIBRATED_SCENE;
    let run = |seed| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        (0..50).map(|_| mutate(base, &mut rng)).collect::<Vec<_>>()
    };
    let a = run(1);
    assert_eq!(a, run(1));
    assert!(a.iter().filter(|m| m.as_str() != base).count() >= 45);
}
