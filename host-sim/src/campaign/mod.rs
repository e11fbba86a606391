//! Monte Carlo campaigns: a spec of base scenarios and axes expanded into numbered cases
//! ([`spec`]), run in shards that write as they go and resume ([`shard`]), merged with checks
//! and percentiles ([`merge`], [`stats`], [`report`]). A case's result depends only on the spec
//! and its id, so a campaign merged from N shards is byte-identical to one run as a single shard.

pub mod cpu;
pub mod merge;
pub mod report;
pub mod row;
pub mod shard;
pub mod spec;
pub mod stats;

pub use merge::{MergeError, Merged, ResultsProblem};
pub use shard::{Manifest, Shard, ShardReport, run_shard};
pub use spec::{Campaign, Case, SpecError, SpecProblem};
