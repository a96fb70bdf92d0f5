//! Property: statistics of shards, written as `deceleration_stats.parquet` and merged with
//! `corridor stats --merge`, equal the statistics of all decelerations at once (count, min,
//! max exactly; mean and M2 up to floating-point reassociation).

use super::util::tmp;
use corridor_pipeline::aggregate::StatsTable;
use corridor_pipeline::chapter3::Chapter3Settings;
use corridor_pipeline::commands::stats::{run_stats, stats_frame, StatsConfig};
use proptest::prelude::*;
use std::collections::BTreeMap;

fn write_table(dir: &std::path::Path, t: &StatsTable) {
    let settings = serde_json::json!({ "chapter3": Chapter3Settings::default() });
    let md = BTreeMap::from([("corridor.settings".to_string(), settings.to_string())]);
    corridor_pipeline::io::write_parquet(&dir.join("deceleration_stats.parquet"), &mut stats_frame(t).unwrap(), &md).unwrap();
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
    #[test]
    fn merged_shards_equal_all_at_once(
        rates in prop::collection::vec((2u32..18, 0u32..3, 0.05f64..3.0, 0usize..4), 1..200),
    ) {
        let d = Chapter3Settings::default().detect;
        let mut all = StatsTable::new(&d);
        let mut shards = vec![StatsTable::new(&d); 4];
        for &(b1, drop, r, shard) in &rates {
            let b2 = b1.saturating_sub(2 + drop);
            all.add_rate(b1, b2, r);
            shards[shard].add_rate(b1, b2, r);
        }
        let dir = tmp("merge-prop");
        let mut dirs = Vec::new();
        for (k, s) in shards.iter().enumerate() {
            let p = dir.join(format!("s{k}"));
            write_table(&p, s);
            dirs.push(p);
        }
        let mut c = StatsConfig::new(Vec::new(), dir.join("merged"));
        c.merge = dirs;
        let merged = run_stats(&c).unwrap().table;
        prop_assert_eq!(merged.len(), all.len());
        for ((k1, a), (k2, b)) in all.iter().zip(merged.iter()) {
            prop_assert_eq!(k1, k2);
            prop_assert_eq!(a.count, b.count);
            prop_assert_eq!((a.min, a.max), (b.min, b.max));
            prop_assert!((a.mean - b.mean).abs() <= 1e-12 * a.mean.abs().max(1.0));
            prop_assert!((a.m2 - b.m2).abs() <= 1e-10 * a.m2.abs().max(1.0), "{} vs {}", a.m2, b.m2);
        }
        // And the merged file on disk reads back to the same table.
        let back = corridor_pipeline::stats_table::read_stats(&dir.join("merged")).unwrap().table;
        prop_assert_eq!(back, merged);
    }
}
