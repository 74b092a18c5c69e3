pub mod onnx_model;
