//! RoboChop vision host.
//!
//! Not built yet: camera sources, YOLO and SAM through ONNX Runtime and the
//! label-and-merge pipeline arrive with the vision issue.
