"""Open a compression run's fields in ParaView, coloured by von Mises stress, particles selectable by id.

The compress stage writes ``fields.xdmf`` (+ ``fields.h5``): point data ``u`` (displacement) and
``contact_pressure``, cell data ``von_Mises`` (Cauchy stress, DG0) and ``particle_id``, one time
step per written load step. This script reads it with ParaView's XDMF reader, moves the mesh to
the deformed configuration (Warp By Vector ``u``), optionally keeps only some particles
(Threshold on ``particle_id``), colours by ``von_Mises`` and goes to the last time step.

Batch (writes a PNG; rendering needs a display: on a machine without one, run it under
``xvfb-run -a`` from Debian's xvfb package; ``--no-render`` only builds the pipeline):
    pvpython demos/paraview_fields.py results/NAME/fields.xdmf --particles 3 7 12 --screenshot vm.png
GUI (File > Open also works; this sets the pipeline up for you):
    FEM_APP_FIELDS=results/NAME/fields.xdmf paraview --script=demos/paraview_fields.py
In the GUI, change the Threshold's range to pick other particles, or use Edit > Find Data with
``particle_id``.
"""

import argparse
import os
import sys

from paraview import simple


GRIDS = ("u", "von_Mises", "particle_id", "contact_pressure")


def build_pipeline(path, particles=None):
    """Readers -> one dataset with all arrays -> warp by u -> (threshold on particle ids).

    DOLFINx writes every function as its own XDMF grid on the same mesh, which ParaView
    reads as separate blocks; one reader per grid joined by Append Attributes gives one
    mesh carrying all arrays. Returns the last filter and the time steps.
    """
    path = os.path.abspath(path)  # absolute: relative names break the link to the .h5 file
    readers, times = [], [0.0]
    for name in GRIDS:
        r = simple.XDMFReader(FileNames=[path])
        # the reader lists the time steps of grid "u" as "u", "u[1]", "u[2]", ...: keep all of them
        r.GridStatus = [g for g in r.GridStatus.Available if g.split("[")[0] == name]
        r.UpdatePipelineInformation()
        times = list(r.TimestepValues) or times
        readers.append(simple.MergeBlocks(Input=r))  # each reader gives a multiblock: flatten it
    joined = simple.AppendAttributes(Input=readers)
    source = simple.WarpByVector(Input=joined, Vectors=["POINTS", "u"], ScaleFactor=1.0)
    if particles:
        parts = []
        for pid in particles:
            t = simple.Threshold(Input=source, Scalars=["CELLS", "particle_id"])
            t.LowerThreshold, t.UpperThreshold = pid - 0.5, pid + 0.5
            parts.append(t)
        source = parts[0] if len(parts) == 1 else simple.AppendDatasets(Input=parts)
    source.UpdatePipeline(time=times[-1])
    return source, times


def show(source, times, screenshot=None):
    view = simple.GetActiveViewOrCreate("RenderView")
    view.ViewTime = times[-1]
    display = simple.Show(source, view)
    simple.ColorBy(display, ("CELLS", "von_Mises"))
    display.RescaleTransferFunctionToDataRange(True, False)
    display.SetScalarBarVisibility(view, True)
    view.ResetCamera()
    if screenshot:
        simple.SaveScreenshot(screenshot, view, ImageResolution=[1200, 900])
    simple.Render(view)


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("fields", nargs="?", default=os.environ.get("FEM_APP_FIELDS"), help="fields.xdmf of a run")
    p.add_argument("--particles", type=int, nargs="+", help="particle ids to keep (default: all)")
    p.add_argument("--screenshot", help="write a PNG of the last time step")
    p.add_argument("--no-render", action="store_true", help="build the pipeline and print array ranges only")
    args = p.parse_args(argv)
    if not args.fields or not os.path.exists(args.fields):
        sys.exit(f"paraview_fields: error: fields file {args.fields!r} not found; pass results/NAME/fields.xdmf")
    source, times = build_pipeline(args.fields, args.particles)
    data = source.CellData
    print(f"time steps: {len(times)} (last {times[-1]:g}); cells: {source.GetDataInformation().GetNumberOfCells()}")
    print(f"particle_id range: {data['particle_id'].GetRange()}; von_Mises range: {data['von_Mises'].GetRange()}")
    if not args.no_render:
        show(source, times, args.screenshot)


if __name__ == "__main__":
    main(sys.argv[1:] if len(sys.argv) > 1 or "FEM_APP_FIELDS" not in os.environ else [])
