// The report's interactive 3D view (docs/report-viewer.md). esbuild bundles this file with
// three.js (third_party/three, MIT) into one script that the report inlines, so that the
// page stays one file that opens offline.
//
// Each viewer is a <div data-viewer="loading"> holding a <script type="application/json">
// with the scene: a binary glTF (base64, metres as glTF requires) of the subject mesh and
// the mapped specimen, made by osteoscale through assimp, and the landmarks and
// attachments, in the subject's frame, mm. GLTFLoader turns spaces in node names into underscores, so the nodes are
// "subject" and "mapped_specimen". When the first frame is drawn the div's data-viewer becomes "ready" (the
// browser test waits for it), or "failed" with the reason in its text.

import * as THREE from 'three';
import { GLTFLoader } from 'three/examples/jsm/loaders/GLTFLoader.js';
import { OrbitControls } from 'three/examples/jsm/controls/OrbitControls.js';

// As the attachment images colour them; via1, via2, ... are all via points.
const ROLE_COLOURS = { origin: 0xe67300, insertion: 0x731abf, via: 0x1a8c4d };
const roleGroup = (role) => (role.startsWith('via') ? 'via' : role);
const SUBJECT_COLOUR = 0xe3d9c9;
const SPECIMEN_COLOUR = 0x6f8fb8;
const LANDMARK_COLOUR = 0x1f4fd1;

function bytesOfBase64(text) {
  const binary = atob(text);
  const bytes = new Uint8Array(binary.length);
  for (let i = 0; i < binary.length; ++i) bytes[i] = binary.charCodeAt(i);
  return bytes.buffer;
}

function element(tag, attributes, text) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attributes || {})) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}

function formatMm(value) {
  return value === null || value === undefined || !Number.isFinite(value) ? 'n/a' : `${value.toFixed(1)} mm`;
}

function startViewer(container) {
  const scene_data = JSON.parse(container.querySelector('script[type="application/json"]').textContent);
  const width = container.clientWidth || 900;
  const height = Math.round(width * 0.6);

  const canvas_box = element('div', { class: 'viewer-canvas' });
  const tooltip = element('div', { class: 'viewer-tooltip', role: 'status' });
  const controls_bar = element('div', { class: 'viewer-controls' });
  container.append(controls_bar, canvas_box, tooltip);

  const renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer: true });
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  renderer.setSize(width, height);
  renderer.setClearColor(0xffffff, 1);
  canvas_box.append(renderer.domElement);

  const scene = new THREE.Scene();
  scene.add(new THREE.HemisphereLight(0xffffff, 0x444444, 2.0));
  const camera = new THREE.PerspectiveCamera(30, width / height, 0.1, 1e5);
  const headlight = new THREE.DirectionalLight(0xffffff, 1.5);
  camera.add(headlight);
  scene.add(camera);
  const controls = new OrbitControls(camera, renderer.domElement);

  const draw = () => renderer.render(scene, camera);
  controls.addEventListener('change', draw);

  const pickable = [];
  const marker_radius = scene_data.marker_radius_mm || 2.0;
  const sphere = new THREE.SphereGeometry(1, 16, 12);

  function addMarkers(points, colour, group_name, describe) {
    const group = new THREE.Group();
    group.name = group_name;
    const material = new THREE.MeshLambertMaterial({ color: colour });
    for (const p of points) {
      const mesh = new THREE.Mesh(sphere, material);
      mesh.position.fromArray(p.position);
      mesh.scale.setScalar(marker_radius);
      mesh.userData.description = describe(p);
      group.add(mesh);
      pickable.push(mesh);
    }
    scene.add(group);
    return group;
  }

  function toggle(label, objects, checked) {
    const box = element('input', { type: 'checkbox' });
    box.checked = checked;
    const apply = () => {
      for (const o of objects) o.visible = box.checked;
      draw();
    };
    box.addEventListener('change', apply);
    const l = element('label');
    l.append(box, document.createTextNode(` ${label}`));
    controls_bar.append(l);
    apply();
  }

  new GLTFLoader().parse(
    bytesOfBase64(scene_data.glb),
    '',
    (gltf) => {
      const subject = gltf.scene.getObjectByName('subject');
      const specimen = gltf.scene.getObjectByName('mapped_specimen');
      if (subject) {
        subject.traverse((o) => {
          if (o.isMesh) o.material = new THREE.MeshStandardMaterial({ color: SUBJECT_COLOUR, roughness: 0.8 });
        });
      }
      if (specimen) {
        specimen.traverse((o) => {
          if (o.isMesh) {
            o.material = new THREE.MeshStandardMaterial({
              color: SPECIMEN_COLOUR, roughness: 0.7, transparent: true, opacity: 0.35, depthWrite: false });
            o.renderOrder = 1;
          }
        });
      }
      gltf.scene.scale.setScalar(1000);  // glTF is in metres; the points are in mm
      scene.add(gltf.scene);

      const landmarks = addMarkers(scene_data.landmarks.map((l) => ({ ...l, position: l.subject })),
                                   LANDMARK_COLOUR, 'landmarks',
                                   (l) => `landmark ${l.name}: residual ${formatMm(l.residual_mm)}`);
      const residual_positions = [];
      for (const l of scene_data.landmarks) residual_positions.push(...l.subject, ...l.mapped);
      const residual_geometry = new THREE.BufferGeometry();
      residual_geometry.setAttribute('position', new THREE.Float32BufferAttribute(residual_positions, 3));
      const residuals = new THREE.LineSegments(residual_geometry, new THREE.LineBasicMaterial({ color: 0x111111 }));
      scene.add(residuals);

      const by_role = {};
      for (const a of scene_data.attachments) (by_role[roleGroup(a.role)] = by_role[roleGroup(a.role)] || []).push(a);
      const attachment_groups = Object.entries(by_role).map(([role, points]) =>
        addMarkers(points, ROLE_COLOURS[role] ?? 0x555555, role,
                   (a) => `${a.muscle} ${a.role}: predicted error ${formatMm(a.predicted_error_mm)}`));

      if (specimen) toggle('mapped specimen (translucent)', [specimen], true);
      if (subject) toggle('subject bone', [subject], true);
      toggle('landmarks and residuals', [landmarks, residuals], true);
      toggle('attachments', attachment_groups, true);
      const legend = element('span', { class: 'viewer-legend' });
      const swatches = [['landmark', LANDMARK_COLOUR],
                        ...Object.keys(by_role).map((role) => [role, ROLE_COLOURS[role] ?? 0x555555])];
      for (const [what, colour] of swatches) {
        const swatch = element('span', { class: 'viewer-swatch' });
        swatch.style.background = `#${colour.toString(16).padStart(6, '0')}`;
        legend.append(swatch, document.createTextNode(` ${what} `));
      }
      controls_bar.append(legend);

      // Frame the whole scene, seen as the first panel of the images sees it (anterior,
      // when the subject has an anatomical frame).
      const box = new THREE.Box3().setFromObject(gltf.scene);
      for (const o of pickable) box.expandByPoint(o.position);
      const centre = box.getCenter(new THREE.Vector3());
      const radius = box.getSize(new THREE.Vector3()).length() / 2;
      const toward_camera = new THREE.Vector3().fromArray(scene_data.toward_camera).normalize();
      const up = new THREE.Vector3().fromArray(scene_data.up).normalize();
      const distance = radius / Math.sin(THREE.MathUtils.degToRad(camera.fov / 2));
      camera.position.copy(centre).addScaledVector(toward_camera, 1.1 * distance);  // a margin
      camera.up.copy(up);
      camera.near = distance / 100;
      camera.far = distance * 10;
      camera.updateProjectionMatrix();
      controls.target.copy(centre);
      controls.update();

      const raycaster = new THREE.Raycaster();
      const pointer = new THREE.Vector2();
      const pick = (event) => {
        const r = renderer.domElement.getBoundingClientRect();
        pointer.set(((event.clientX - r.left) / r.width) * 2 - 1, -((event.clientY - r.top) / r.height) * 2 + 1);
        raycaster.setFromCamera(pointer, camera);
        const hit = raycaster.intersectObjects(pickable.filter((o) => o.parent.visible), false)[0];
        tooltip.textContent = hit ? hit.object.userData.description : '';
      };
      renderer.domElement.addEventListener('pointermove', pick);
      renderer.domElement.addEventListener('click', pick);

      // For the browser test: where a marker (an attachment, else a landmark) is drawn,
      // in CSS pixels of the canvas.
      const markers = [...attachment_groups.flatMap((g) => g.children), ...landmarks.children];
      container.osteoscaleViewer = {
        screenPositionOfMarker(index) {
          const marker = markers[index];
          if (!marker) return null;
          const p = marker.getWorldPosition(new THREE.Vector3()).project(camera);
          const r = renderer.domElement.getBoundingClientRect();
          return [(p.x + 1) / 2 * r.width, (1 - p.y) / 2 * r.height];
        },
      };

      draw();
      container.dataset.viewer = 'ready';
    },
    (error) => {
      container.dataset.viewer = 'failed';
      container.append(element('p', {}, `The 3D view could not be drawn: ${error.message || error}`));
      console.error(error);
    });
}

for (const container of document.querySelectorAll('[data-viewer]')) {
  try {
    startViewer(container);
  } catch (error) {
    container.dataset.viewer = 'failed';
    container.append(element('p', {}, `The 3D view could not be drawn: ${error.message || error}`));
    console.error(error);
  }
}
