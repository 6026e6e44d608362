//! skimmer-sim: the skimmer robot.
