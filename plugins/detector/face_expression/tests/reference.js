// Reference results from face-api's own JavaScript (the npm package this plugin reads its
// weights from), for the C++ networks to be checked against.
//
//   node reference.js [--model DIR] CROP.ppm...
//   node reference.js [--model DIR] --detect [--min-confidence C] [--max-results N] IMAGE.ppm...
//   node reference.js [--model DIR] --tiny [--input-size S] [--score-threshold T] IMAGE.ppm...
//
// Each CROP or IMAGE is a binary PPM (P6, maxval 255, RGB), so the reference and the C++ side
// read exactly the same pixels (no JPEG decoder in between). Prints one JSON object per line:
//   expressions: {"file": "...", "width": W, "height": H, "probabilities": [neutral, happy,
//     sad, angry, fearful, disgusted, surprised]}
//   --detect (SSD MobileNet v1, faceapi.detectAllFaces with SsdMobilenetv1Options):
//     {"file": "...", "width": W, "height": H, "faces": [{"x", "y", "width", "height",
//      "score"}...], "scores": [the face score of each of the 5118 anchors]}
//   --tiny (TinyFaceDetector, faceapi.detectAllFaces with TinyFaceDetectorOptions):
//     {"file", "width", "height", "faces": [...as above], "cells": N, "grid": [the network's
//      raw N x N x 25 output, row-major HWC]}
// The tf backend is 'cpu' (float32, deterministic); the wasm backend needs its .wasm files
// located at run time, which this fixture does not need.
'use strict';

const fs = require('fs');
const path = require('path');

const faceapi = require('@vladmandic/face-api/dist/face-api.node-wasm.js');
const tf = faceapi.tf;

function readPpm(file) {
  const bytes = fs.readFileSync(file);
  // Header: "P6" then width, height, maxval as whitespace-separated decimals ('#' comments
  // run to the end of the line); exactly one whitespace byte precedes the pixels.
  let pos = 0;
  const token = () => {
    for (;;) {
      while (pos < bytes.length && /\s/.test(String.fromCharCode(bytes[pos]))) pos++;
      if (bytes[pos] !== 0x23) break;
      while (pos < bytes.length && bytes[pos] !== 0x0a) pos++;
    }
    const start = pos;
    while (pos < bytes.length && !/\s/.test(String.fromCharCode(bytes[pos]))) pos++;
    return bytes.toString('latin1', start, pos);
  };
  const magic = token();
  const width = Number(token());
  const height = Number(token());
  const maxval = Number(token());
  pos++;
  if (magic !== 'P6' || maxval !== 255 || !(width > 0) || !(height > 0))
    throw new Error(`${file}: not a binary 8-bit PPM (magic ${magic}, maxval ${maxval})`);
  const size = width * height * 3;
  if (bytes.length - pos < size)
    throw new Error(`${file}: ${bytes.length - pos} pixel bytes, expected ${size}`);
  return { width, height, rgb: bytes.subarray(pos, pos + size) };
}

// A model's weights as tfjs decodes them from its manifest and shards.
function readWeightMap(modelDir, manifestName) {
  const manifest = JSON.parse(fs.readFileSync(path.join(modelDir, manifestName), 'utf8'));
  const specs = manifest.flatMap((group) => group.weights);
  const shards = manifest.flatMap((group) => group.paths.map((p) => fs.readFileSync(path.join(modelDir, p))));
  const joined = Buffer.concat(shards);
  const buffer = joined.buffer.slice(joined.byteOffset, joined.byteOffset + joined.byteLength);
  return tf.io.decodeWeights(buffer, specs);
}

async function main() {
  const args = process.argv.slice(2);
  let modelDir = path.join(path.dirname(require.resolve('@vladmandic/face-api/package.json')), 'model');
  const files = [];
  let detect = false;
  let tiny = false;
  const ssdOptions = {};
  const tinyOptions = {};
  for (let i = 0; i < args.length; i++) {
    if (args[i] === '--model') modelDir = args[++i];
    else if (args[i] === '--detect') detect = true;
    else if (args[i] === '--min-confidence') ssdOptions.minConfidence = Number(args[++i]);
    else if (args[i] === '--max-results') ssdOptions.maxResults = Number(args[++i]);
    else if (args[i] === '--tiny') tiny = true;
    else if (args[i] === '--input-size') tinyOptions.inputSize = Number(args[++i]);
    else if (args[i] === '--score-threshold') tinyOptions.scoreThreshold = Number(args[++i]);
    else files.push(args[i]);
  }
  if (files.length === 0) {
    process.stderr.write('usage: node reference.js [--model DIR] [--detect [--min-confidence C] [--max-results N] | '
      + '--tiny [--input-size S] [--score-threshold T]] FILE.ppm...\n');
    process.exit(2);
  }

  await tf.setBackend('cpu');
  await tf.ready();

  if (tiny) {
    faceapi.nets.tinyFaceDetector.loadFromWeightMap(readWeightMap(modelDir, 'tiny_face_detector_model-weights_manifest.json'));
    const options = new faceapi.TinyFaceDetectorOptions(tinyOptions);
    // The raw output grid, taken from the forward pass detectAllFaces runs (as for --detect).
    const net = faceapi.nets.tinyFaceDetector;
    const forwardInput = net.forwardInput.bind(net);
    let grid = null;
    let cells = 0;
    net.forwardInput = (netInput, inputSize) => {
      const out = forwardInput(netInput, inputSize);
      cells = out.shape[1];
      grid = Array.from(out.dataSync());
      return out;
    };
    for (const file of files) {
      const image = readPpm(file);
      const input = tf.tensor3d(Float32Array.from(image.rgb), [image.height, image.width, 3], 'float32');
      grid = null;
      const detections = await faceapi.detectAllFaces(input, options);
      if (!grid) throw new Error('detectAllFaces did not run TinyFaceDetector.forwardInput');
      const faces = detections.map((d) => ({ x: d.box.x, y: d.box.y, width: d.box.width, height: d.box.height, score: d.score }));
      input.dispose();
      process.stdout.write(JSON.stringify({ file, width: image.width, height: image.height, faces, cells, grid }) + '\n');
    }
    process.stdout.write(JSON.stringify({ backend: tf.getBackend(), inputSize: options.inputSize, scoreThreshold: options.scoreThreshold }) + '\n');
    return;
  }

  if (detect) {
    faceapi.nets.ssdMobilenetv1.loadFromWeightMap(readWeightMap(modelDir, 'ssd_mobilenetv1_model-weights_manifest.json'));
    const options = new faceapi.SsdMobilenetv1Options(ssdOptions);
    // The scores of every anchor before suppression (what locateFaces thresholds), taken from
    // the forward pass detectAllFaces runs, so that each image goes through the network once.
    const net = faceapi.nets.ssdMobilenetv1;
    const forwardInput = net.forwardInput.bind(net);
    let scores = null;
    net.forwardInput = (netInput) => {
      const out = forwardInput(netInput);
      scores = Array.from(out.scores[0].dataSync());
      return out;
    };
    for (const file of files) {
      const image = readPpm(file);
      const input = tf.tensor3d(Float32Array.from(image.rgb), [image.height, image.width, 3], 'float32');
      scores = null;
      const detections = await faceapi.detectAllFaces(input, options);
      if (!scores) throw new Error('detectAllFaces did not run SsdMobilenetv1.forwardInput');
      const faces = detections.map((d) => ({ x: d.box.x, y: d.box.y, width: d.box.width, height: d.box.height, score: d.score }));
      input.dispose();
      process.stdout.write(JSON.stringify({ file, width: image.width, height: image.height, faces, scores }) + '\n');
    }
    process.stdout.write(JSON.stringify({ backend: tf.getBackend(), minConfidence: options.minConfidence, maxResults: options.maxResults }) + '\n');
    return;
  }

  faceapi.nets.faceExpressionNet.loadFromWeightMap(readWeightMap(modelDir, 'face_expression_model-weights_manifest.json'));

  for (const file of files) {
    const crop = readPpm(file);
    const input = tf.tensor3d(Float32Array.from(crop.rgb), [crop.height, crop.width, 3], 'float32');
    const expressions = await faceapi.nets.faceExpressionNet.predictExpressions(input);
    input.dispose();
    const probabilities = faceapi.FACE_EXPRESSION_LABELS.map((label) => expressions[label]);
    process.stdout.write(JSON.stringify({ file, width: crop.width, height: crop.height, probabilities }) + '\n');
  }
  process.stdout.write(JSON.stringify({ backend: tf.getBackend(), labels: faceapi.FACE_EXPRESSION_LABELS }) + '\n');
}

main().catch((e) => {
  process.stderr.write(`reference.js: ${e.stack || e}\n`);
  process.exit(1);
});
