//! ONNX models built for tests, whose outputs are known: a YOLO-Pose-shaped
//! constant output plus a term that reads the input's mean. Shared by the
//! adapter's tests and the command line's (included by path).

use std::path::Path;

use pa_adapter::pose::onnx::tract_onnx::pb::{
    attribute_proto, tensor_proto, tensor_shape_proto, type_proto, AttributeProto, GraphProto,
    ModelProto, NodeProto, OperatorSetIdProto, TensorProto, TensorShapeProto, TypeProto,
    ValueInfoProto,
};
use prost::Message;

/// The input side, pixels.
pub const SIDE: i64 = 64;

fn floats(name: &str, dims: &[i64], data: Vec<f32>) -> TensorProto {
    TensorProto {
        name: name.into(),
        dims: dims.to_vec(),
        data_type: tensor_proto::DataType::Float as i32,
        float_data: data,
        ..Default::default()
    }
}

fn node(op: &str, inputs: &[&str], output: &str, attribute: Vec<AttributeProto>) -> NodeProto {
    NodeProto {
        op_type: op.into(),
        input: inputs.iter().map(|s| s.to_string()).collect(),
        output: vec![output.into()],
        name: output.into(),
        attribute,
        ..Default::default()
    }
}

/// Writes a model with input `images` `[1, 3, 64, 64]` and output
/// `output0 = C + mean(images) * D`, shaped `[1, channels, anchors]`: `C`
/// holds `rows` (one per anchor: box, class scores, `x y v` per keypoint),
/// `D` is 64 at (`reads_mean.0` channel, `reads_mean.1` anchor), else 0.
#[allow(dead_code)]
pub fn write_pose_model(path: &Path, rows: &[Vec<f32>], reads_mean: Option<(usize, usize)>) {
    let (anchors, channels) = (rows.len(), rows[0].len());
    let mut c = vec![0.0; channels * anchors];
    for (i, r) in rows.iter().enumerate() {
        for (k, v) in r.iter().enumerate() {
            c[k * anchors + i] = *v;
        }
    }
    let mut d = vec![0.0; channels * anchors];
    if let Some((ch, anchor)) = reads_mean {
        d[ch * anchors + anchor] = SIDE as f32;
    }
    let shape3 = TensorProto {
        name: "shape3".into(),
        dims: vec![3],
        data_type: tensor_proto::DataType::Int64 as i32,
        int64_data: vec![1, 1, 1],
        ..Default::default()
    };
    let dims = |d: &[i64]| TensorShapeProto {
        dim: d
            .iter()
            .map(|v| tensor_shape_proto::Dimension {
                value: Some(tensor_shape_proto::dimension::Value::DimValue(*v)),
                ..Default::default()
            })
            .collect(),
    };
    let input = ValueInfoProto {
        name: "images".into(),
        r#type: Some(TypeProto {
            value: Some(type_proto::Value::TensorType(type_proto::Tensor {
                elem_type: tensor_proto::DataType::Float as i32,
                shape: Some(dims(&[1, 3, SIDE, SIDE])),
            })),
            ..Default::default()
        }),
        ..Default::default()
    };
    let keepdims = AttributeProto {
        name: "keepdims".into(),
        r#type: attribute_proto::AttributeType::Int as i32,
        i: 1,
        ..Default::default()
    };
    let shape = [1, channels as i64, anchors as i64];
    let graph = GraphProto {
        name: "pose".into(),
        node: vec![
            node("ReduceMean", &["images"], "mean", vec![keepdims]),
            node("Reshape", &["mean", "shape3"], "mean3", vec![]),
            node("Mul", &["mean3", "D"], "scaled", vec![]),
            node("Add", &["C", "scaled"], "output0", vec![]),
        ],
        initializer: vec![floats("C", &shape, c), floats("D", &shape, d), shape3],
        input: vec![input],
        output: vec![ValueInfoProto {
            name: "output0".into(),
            ..Default::default()
        }],
        ..Default::default()
    };
    let model = ModelProto {
        ir_version: 8,
        opset_import: vec![OperatorSetIdProto {
            domain: String::new(),
            version: 13,
        }],
        producer_name: "physical-agent tests".into(),
        graph: Some(graph),
        ..Default::default()
    };
    std::fs::write(path, model.encode_to_vec()).unwrap();
}
