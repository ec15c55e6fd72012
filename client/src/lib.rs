//! Typed async client for motionmapd.
