// Loads each glTF/GLB file given with three.js's GLTFLoader under Node (npm package three) and
// prints one JSON line per file: its scenes, and the meshes of the default scene (gltf.scene)
// with their triangle counts and bounding boxes; any LOD object three.js built is listed too.
// Used to measure what three.js shows of `sdv decode --bytes` output (README, "glTF"). Usage:
//   node tests/three_load.mjs NODE_MODULES_DIR FILE...
import fs from 'fs';
import path from 'path';
import { pathToFileURL } from 'url';
const mods = process.argv[2];
const THREE = await import(pathToFileURL(path.join(mods, 'three/build/three.module.js')).href);
const { GLTFLoader } = await import(pathToFileURL(path.join(mods, 'three/examples/jsm/loaders/GLTFLoader.js')).href);
for (const f of process.argv.slice(3)) {
  const b = fs.readFileSync(f);
  const ab = b.buffer.slice(b.byteOffset, b.byteOffset + b.byteLength);
  const gltf = await new Promise((res, rej) => new GLTFLoader().parse(ab, '', res, rej));
  const describe = (root) => {
    const out = [];
    root.traverse((o) => {
      if (o.isMesh) {
        const idx = o.geometry.index;
        o.geometry.computeBoundingBox();
        const bb = o.geometry.boundingBox;
        out.push({ name: o.name, parent: o.parent && o.parent.type, tris: idx ? idx.count / 3 : 0,
          min: bb.min.toArray().map((v) => +v.toFixed(3)), max: bb.max.toArray().map((v) => +v.toFixed(3)) });
      }
      if (o.isLOD) out.push({ lod: o.name, levels: o.levels.map((l) => l.distance) });
    });
    return out;
  };
  console.log(JSON.stringify({ file: f, scenes: gltf.scenes.length, defaultScene: describe(gltf.scene),
    allScenes: gltf.scenes.map((s) => s.name),
    allSceneTris: gltf.scenes.map((s) => describe(s).map((m) => m.tris)) }));
}
