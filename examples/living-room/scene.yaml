# The living room: Bitterli's Mitsuba port of "The Grey & White Room" by Wig42
# (CC-BY 3.0). Made by tests/tools/living_room.py from
# ../shared/scenes/living-room/scene.json; do not edit by hand.
materials:
  Dirt: { diffuse: [0.098504, 0.045968, 0.035887], two_sided: true }
  Floor: { texture: ../../../shared/scenes/living-room/textures/wood.jpg, two_sided: true }
  TableWood: { texture: ../../../shared/scenes/living-room/textures/wood5.jpg, two_sided: true }
  Sofa: { diffuse: [1, 1, 1], two_sided: true }
  SofaLegs: { diffuse: [0.1, 0.1, 0.1], two_sided: true }
  Walls: { diffuse: [0.1, 0.1, 0.1], two_sided: true }
  Paneling: { diffuse: [0.8, 0.8, 0.8], two_sided: true }
  Mirror: { diffuse: [0.9, 0.9, 0.9], two_sided: true }
  BrushedStainlessSteel: { diffuse: [0.578596, 0.578596, 0.578596], two_sided: true }
  MattePaint: { diffuse: [0.578596, 0.578596, 0.578596], two_sided: true }
  Painting: { texture: ../../../shared/scenes/living-room/textures/picture8.jpg, two_sided: true }
  PaintingBack: { diffuse: [0.26, 0.25, 0.14], two_sided: true }
  PlantPot: { diffuse: [0.1, 0.1, 0.1], two_sided: true }
  FireplaceGlass: { diffuse: [0.9, 0.9, 0.9], two_sided: true }
  Transluscent: { diffuse: [0.9, 0.9, 0.9], two_sided: true }
  Leaves: { texture: ../../../shared/scenes/living-room/textures/leaf.png, mask: ../../../shared/scenes/living-room/textures/leaf.png, two_sided: true }
  Branches: { diffuse: [0.160444, 0.0824142, 0.0199178], two_sided: true }
  BottleCap: { diffuse: [0.456263, 0, 0], two_sided: true }
objects:
  - { name: Mesh038, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh038.obj, material: Paneling }
  - { name: Mesh036, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh036.obj, material: Transluscent }
  - { name: Mesh035, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh035.obj, material: MattePaint }
  - { name: Mesh041, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh041.obj, material: BrushedStainlessSteel }
  - { name: Mesh040, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh040.obj, material: Transluscent }
  - { name: Mesh028, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh028.obj, material: MattePaint }
  - { name: Mesh022, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh022.obj, material: BrushedStainlessSteel }
  - { name: Mesh020, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh020.obj, material: PlantPot }
  - { name: Mesh026, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh026.obj, material: Dirt }
  - { name: Mesh018, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh018.obj, material: Branches }
  - { name: Mesh025, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh025.obj, material: Leaves }
  - { name: Mesh060, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh060.obj, material: Branches }
  - { name: Mesh032, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh032.obj, material: Leaves }
  - { name: Mesh016, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh016.obj, material: BrushedStainlessSteel }
  - { name: Mesh015, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh015.obj, material: BrushedStainlessSteel }
  - { name: Mesh029, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh029.obj, material: Paneling }
  - { name: Mesh043, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh043.obj, material: Paneling }
  - { name: Mesh033, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh033.obj, material: Paneling }
  - { name: Mesh046, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh046.obj, material: Paneling }
  - { name: Mesh049, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh049.obj, material: BrushedStainlessSteel }
  - { name: Mesh039, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh039.obj, material: Paneling }
  - { name: Mesh027, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh027.obj, material: Paneling }
  - { name: Mesh050, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh050.obj, material: Paneling }
  - { name: Mesh052, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh052.obj, material: BrushedStainlessSteel }
  - { name: Mesh048, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh048.obj, material: Paneling }
  - { name: Mesh024, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh024.obj, material: Paneling }
  - { name: Mesh054, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh054.obj, material: Walls }
  - { name: Mesh055, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh055.obj, material: Paneling }
  - { name: Mesh056, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh056.obj, material: FireplaceGlass }
  - { name: Mesh045, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh045.obj, material: Mirror }
  - { name: Mesh063, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh063.obj, material: Paneling }
  - { name: Mesh057, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh057.obj, material: MattePaint }
  - { name: Mesh019, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh019.obj, material: Floor }
  - { name: Mesh059, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh059.obj, material: Walls }
  - { name: Mesh042, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh042.obj, material: MattePaint }
  - { name: Mesh051, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh051.obj, material: Paneling }
  - { name: Mesh061, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh061.obj, material: Paneling }
  - { name: Mesh047, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh047.obj, material: Sofa }
  - { name: Mesh062, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh062.obj, material: Sofa }
  - { name: Mesh064, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh064.obj, material: Sofa }
  - { name: Mesh014, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh014.obj, material: Sofa }
  - { name: Mesh013, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh013.obj, material: Sofa }
  - { name: Mesh034, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh034.obj, material: Sofa }
  - { name: Mesh021, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh021.obj, material: SofaLegs }
  - { name: Mesh012, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh012.obj, material: MattePaint }
  - { name: Mesh011, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh011.obj, material: MattePaint }
  - { name: Mesh053, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh053.obj, material: MattePaint }
  - { name: Mesh010, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh010.obj, material: PlantPot }
  - { name: Mesh009, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh009.obj, material: Dirt }
  - { name: Mesh017, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh017.obj, material: Branches }
  - { name: Mesh058, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh058.obj, material: Leaves }
  - { name: Mesh008, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh008.obj, material: Branches }
  - { name: Mesh007, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh007.obj, material: Leaves }
  - { name: Mesh023, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh023.obj, material: Painting }
  - { name: Mesh006, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh006.obj, material: MattePaint }
  - { name: Mesh005, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh005.obj, material: PaintingBack }
  - { name: Mesh004, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh004.obj, material: TableWood }
  - { name: Mesh003, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh003.obj, material: TableWood }
  - { name: Mesh001, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh001.obj, material: BottleCap, transform: { matrix: [[1, 0, 0, 0.634815], [0, 1, 0, 0], [0, 0, 1, -0.151441], [0, 0, 0, 1]] } }
  - { name: Mesh000, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh000.obj, material: TableWood, transform: { matrix: [[1, 0, 0, 0.634815], [0, 1, 0, 0], [0, 0, 1, -0.195609], [0, 0, 0, 1]] } }
  - { name: Mesh037, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh037.obj, material: TableWood, transform: { matrix: [[1, 0, 0, 0.634815], [0, 1, 0, 0], [0, 0, 1, -0.195609], [0, 0, 0, 1]] } }
  - { name: Mesh031, shape: obj, file: ../../../shared/scenes/living-room/models/Mesh031.obj, material: TableWood, transform: { matrix: [[1, 0, 0, 0.634815], [0, 1, 0, 0], [0, 0, 1, -0.195609], [0, 0, 0, 1]] } }
cameras:
  main:
    to_world: [[0.264209, 0.071763, -0.961792, 5.10518], [-2.81996e-08, 0.997228, 0.074407, 0.731065], [0.964465, -0.019659, 0.263476, -2.31789], [0, 0, 0, 1]]
    fov: 90
    fov_axis: x
    resolution: [320, 180]
environment:
  map: ../../../shared/scenes/living-room/textures/Sky 19.exr
  transform: { matrix: [[-4.37114e-08, 0, 1, 0], [0, 1, 0, 0], [-1, 0, -4.37114e-08, 0], [0, 0, 0, 1]] }
