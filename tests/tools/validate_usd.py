"""Validates a USD file with pxr.UsdValidation (PyPI usd-core); exits 1 listing any error.

    python3 tests/tools/validate_usd.py FILE.usda
"""
import sys

from pxr import Sdf, Usd, UsdGeom, UsdShade, UsdValidation

path = sys.argv[1]
stage = Usd.Stage.Open(path)
if stage is None:
    sys.exit(f"{path}: cannot open")

registry = UsdValidation.ValidationRegistry()
validators = registry.GetOrLoadAllValidators()
context = UsdValidation.ValidationContext(validators)
errors = context.Validate(stage)
bad = [e for e in errors if e.GetType() == UsdValidation.ValidationErrorType.Error]
for e in errors:
    print(f"{e.GetType()}: {e.GetIdentifier()}: {e.GetMessage()}")

# Beyond the validators: the structure the asset promises.
facts = []
default = stage.GetDefaultPrim()
if not default or default.GetName() != "Facade":
    facts.append("defaultPrim is not /Facade")
if UsdGeom.GetStageUpAxis(stage) != UsdGeom.Tokens.y:
    facts.append("upAxis is not Y")
if not stage.HasAuthoredMetadata("metersPerUnit"):
    facts.append("metersPerUnit is not set")
meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
if len(meshes) != 6:
    facts.append(f"expected 6 meshes, found {len(meshes)}")
for m in meshes:
    mesh = UsdGeom.Mesh(m)
    n = len(mesh.GetPointsAttr().Get() or [])
    st = UsdGeom.PrimvarsAPI(m).GetPrimvar("st")
    if not st or len(st.Get() or []) != n:
        facts.append(f"{m.GetPath()}: primvars:st does not match the points")
    material, _ = UsdShade.MaterialBindingAPI(m).ComputeBoundMaterial()
    if not material:
        facts.append(f"{m.GetPath()}: no bound material")
        continue
    shader = material.ComputeSurfaceSource()[0]
    src = shader.GetInput("emissiveColor").GetConnectedSources()[0]
    tex = UsdShade.Shader(src[0].source.GetPrim())
    if tex.GetIdAttr().Get() != "UsdUVTexture":
        facts.append(f"{m.GetPath()}: emissiveColor does not come from a UsdUVTexture")
    f = tex.GetInput("file").Get()
    if not f or not f.resolvedPath:
        facts.append(f"{m.GetPath()}: texture file {f} does not resolve")
for f in facts:
    print("error:", f)
if bad or facts:
    sys.exit(1)
print(f"{path}: valid ({len(errors)} messages, no errors)")
