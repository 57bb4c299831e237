// Reference probabilities from face-api's own JavaScript (the npm package this plugin reads
// its weights from), for the C++ network to be checked against.
//
//   node reference.js [--model DIR] CROP.ppm...
//
// Each CROP is a binary PPM (P6, maxval 255, RGB), so the reference and the C++ side read
// exactly the same pixels (no JPEG decoder in between). Prints one JSON object per line:
//   {"file": "...", "width": W, "height": H, "probabilities": [neutral, happy, sad, angry,
//    fearful, disgusted, surprised]}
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

async function main() {
  const args = process.argv.slice(2);
  let modelDir = path.join(path.dirname(require.resolve('@vladmandic/face-api/package.json')), 'model');
  const files = [];
  for (let i = 0; i < args.length; i++) {
    if (args[i] === '--model') modelDir = args[++i];
    else files.push(args[i]);
  }
  if (files.length === 0) {
    process.stderr.write('usage: node reference.js [--model DIR] CROP.ppm...\n');
    process.exit(2);
  }

  await tf.setBackend('cpu');
  await tf.ready();

  const manifest = JSON.parse(fs.readFileSync(path.join(modelDir, 'face_expression_model-weights_manifest.json'), 'utf8'));
  const specs = manifest.flatMap((group) => group.weights);
  const shards = manifest.flatMap((group) => group.paths.map((p) => fs.readFileSync(path.join(modelDir, p))));
  const joined = Buffer.concat(shards);
  const buffer = joined.buffer.slice(joined.byteOffset, joined.byteOffset + joined.byteLength);
  faceapi.nets.faceExpressionNet.loadFromWeightMap(tf.io.decodeWeights(buffer, specs));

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
