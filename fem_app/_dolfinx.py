"""Every DOLFINx call whose signature differs between DOLFINx versions.

Written for DOLFINx 0.5.2 (Debian 12). A port to a newer DOLFINx should only
need to touch this module. Other modules import dolfinx for stable API
(``fem.Function``, ``fem.form``, UFL) but go through these helpers for anything
version specific: raw ``dolfinx.cpp`` calls (which need ``mesh._mesh`` in 0.5.x),
mesh creation from arrays, gmsh conversion, interpolation points, XDMF and
PETSc matrix creation from sparsity patterns.

Known 0.5.2 facts relied on here: ``gmshio.read_from_msh`` is
broken (we merge the file into gmsh and call ``model_to_mesh``);
``FiniteElement.interpolation_points`` is a method; ``VectorFunctionSpace``
takes ``(mesh, ("Lagrange", 1))``.
"""

from __future__ import annotations

import dolfinx
import dolfinx.cpp
import dolfinx.jit
import dolfinx.mesh
import numpy as np


def _quiet_form_compiler() -> None:
    """Compile FFCx's generated C with ``-w``: gcc warns about unused tabulation constants in
    the contact and boundary forms, and since the compiler is a child process its warnings went
    straight to the terminal (and to a sweep's logs), past the logging routed by the CLI. The flag
    changes no generated code; it is added to the default JIT parameters of DOLFINx 0.5
    (``dolfinx.jit.DOLFINX_DEFAULT_JIT_PARAMETERS``), so user JSON parameter files still apply."""
    params = dolfinx.jit.DOLFINX_DEFAULT_JIT_PARAMETERS
    args, doc = params["cffi_extra_compile_args"]
    if "-w" not in args:
        params["cffi_extra_compile_args"] = ([*args, "-w"], doc)


_quiet_form_compiler()

# --- compress core (fem_app.compress: problem, solver, outputs, particle preconditioner) ---------


def cpp_mesh(msh):
    """The C++ mesh object that ``dolfinx.cpp`` functions expect (``msh._mesh`` in 0.5.x)."""
    return getattr(msh, "_mesh", msh)


def interpolation_points(V):
    """Reference interpolation points of a function space's element."""
    ip = V.element.interpolation_points
    return ip() if callable(ip) else ip


def gmsh_model_to_mesh(model, comm, rank: int = 0, gdim: int = 3):
    """(mesh, cell_tags, facet_tags) from the physical groups of a gmsh model living on ``rank``."""
    import dolfinx.io.gmshio

    return dolfinx.io.gmshio.model_to_mesh(model, comm, rank, gdim=gdim)


def vector_function_space(msh, degree: int):
    """Vector Lagrange space of the given degree."""
    import dolfinx.fem

    return dolfinx.fem.VectorFunctionSpace(msh, ("Lagrange", degree))


def scalar_function_space(msh, family: str, degree: int):
    """Scalar space of a finite element family ("Lagrange", "DG") and degree."""
    import dolfinx.fem

    return dolfinx.fem.FunctionSpace(msh, (family, degree))


def function_vector(function):
    """The PETSc vector sharing the (owned + ghost) values of a Function (``Function.vector`` in 0.5)."""
    return function.vector


def destroy_function_vectors(functions) -> None:
    """Destroy the PETSc vectors that wrap these Functions' arrays (0.5: made on the first use
    of ``.vector`` and kept in ``_petsc_x``, None before). Left to the garbage collector
    under MPI they can deadlock PetscFinalize (see NewtonSolver.destroy)."""
    for f in functions:
        if f._petsc_x is not None:
            f._petsc_x.destroy()
            f._petsc_x = None


def cell_dofs(V) -> np.ndarray:
    """(local cells, dofs per cell) array of the dof indices of every local cell (owned, then ghost)."""
    return V.dofmap.list.array.reshape(-1, V.dofmap.dof_layout.num_dofs)


def cell_nodes(msh) -> np.ndarray:
    """(local cells, nodes per cell) array of the geometry node indices (rows of ``msh.geometry.x``)."""
    dofmap = msh.geometry.dofmap
    return dofmap.array.reshape(-1, len(dofmap.links(0)))


def matrix_with_extra_blocks(J_form, inserters=()):
    """PETSc matrix of bilinear form ``J_form`` whose sparsity also holds extra blocks.

    Each callable in ``inserters`` receives the unassembled DOLFINx sparsity pattern
    and may ``insert`` local block indices before it is assembled. Without inserters
    this is ``dolfinx.fem.petsc.create_matrix``.
    """
    import dolfinx.fem
    import dolfinx.fem.petsc

    if not inserters:
        return dolfinx.fem.petsc.create_matrix(J_form)
    sp = dolfinx.fem.create_sparsity_pattern(J_form)
    for insert in inserters:
        insert(sp)
    sp.assemble()
    return dolfinx.cpp.la.petsc.create_matrix(J_form.mesh.comm, sp)


def petsc_block_vector(index_map, bs: int):
    """A ghosted PETSc vector on ``index_map`` with block size ``bs``."""
    import dolfinx.la

    return dolfinx.la.create_petsc_vector(index_map, bs)


def xdmf_file(comm, path, mode: str):
    """An XDMF file (HDF5 data) opened with ``mode`` 'w', 'a' or 'r'."""
    import dolfinx.io

    return dolfinx.io.XDMFFile(comm, str(path), mode)


# --- mesh stage (fem_app.mesh): mesh creation, tags, XDMF -------------------------------------


def create_tet_mesh(comm, cells: np.ndarray, x: np.ndarray, cell_ranks: np.ndarray | None = None):
    """Distributed P1 tetrahedral mesh from cells (m, 4) of input node indices and nodes (n, 3).

    The input may live on one rank (other ranks pass (0, 4) / (0, 3) arrays) or be
    split in blocks across ranks (node index = global input row). ``cell_ranks`` (m,):
    the rank that is to own each of this rank's input cells, in place of DOLFINx's graph
    partitioner (no ghost cells are added: meant for partitions whose parts share no facet).
    """
    import ufl

    domain = ufl.Mesh(ufl.VectorElement("Lagrange", ufl.tetrahedron, 1))
    cells, x = np.asarray(cells, np.int64), np.asarray(x, float)
    if cell_ranks is None or comm.size == 1:
        return dolfinx.mesh.create_mesh(comm, cells, x, domain)
    dest = np.asarray(cell_ranks, np.int32).reshape(-1, 1)
    if len(dest) != len(cells):
        raise ValueError(f"cell_ranks has {len(dest)} entries for {len(cells)} cells")

    def partitioner(_comm, _nparts, _tdim, _cells, _ghost_mode):  # 0.5.2 signature (0.6+: 4 arguments)
        return dolfinx.cpp.graph.AdjacencyList_int32(dest)

    return dolfinx.mesh.create_mesh(comm, cells, x, domain, dolfinx.mesh.GhostMode.shared_facet, partitioner)


def cells_as_input_nodes(msh) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(owned cells (m, k) as input node indices, input index of every local node, node coordinates (n, 3))."""
    nown = msh.topology.index_map(msh.topology.dim).size_local
    dofmap = msh.geometry.dofmap.array.reshape(-1, len(msh.geometry.dofmap.links(0)))
    igi = np.asarray(msh.geometry.input_global_indices, np.int64)
    return igi[dofmap[:nown]], igi, np.asarray(msh.geometry.x, float)


def entities_as_input_nodes(msh, dim: int, entities: np.ndarray) -> np.ndarray:
    """Vertices of mesh entities of dimension ``dim`` (local indices) as input node indices (P1 geometry)."""
    geo = dolfinx.cpp.mesh.entities_to_geometry(cpp_mesh(msh), dim, np.asarray(entities, np.int32), False)
    igi = np.asarray(msh.geometry.input_global_indices, np.int64)
    return igi[np.asarray(geo, np.int64).reshape(len(entities), -1)]


def gmsh_node_permutation(cell_type: str, num_nodes: int) -> np.ndarray:
    """Permutation p with dolfinx_nodes = gmsh_nodes[p] for a cell type name ("tetrahedron", "triangle")."""
    return np.asarray(dolfinx.cpp.io.perm_gmsh(dolfinx.cpp.mesh.to_type(cell_type), num_nodes))


def meshtags_from_input_entities(msh, dim: int, entities: np.ndarray, values: np.ndarray):
    """MeshTags of entities given by *input* node indices (as passed to create_mesh), from any rank."""
    local_entities, local_values = dolfinx.cpp.io.distribute_entity_data(
        cpp_mesh(msh), dim, np.asarray(entities, np.int64), np.asarray(values, np.int32))
    msh.topology.create_connectivity(dim, 0)
    adj = dolfinx.cpp.graph.AdjacencyList_int32(local_entities)
    return dolfinx.mesh.meshtags_from_entities(msh, dim, adj, np.asarray(local_values, np.int32))


def exterior_facets(msh) -> np.ndarray:
    """Local indices of exterior facets (owned and ghost) of a mesh."""
    tdim = msh.topology.dim
    msh.topology.create_connectivity(tdim - 1, tdim)
    return np.asarray(dolfinx.mesh.exterior_facet_indices(msh.topology), np.int32)


def write_xdmf_mesh(comm, path, msh, tags) -> None:
    """Write a mesh (Grid name "mesh") and MeshTags (each under its ``.name``) to an XDMF/HDF5 pair."""
    import dolfinx.io

    tdim = msh.topology.dim
    msh.topology.create_connectivity(tdim - 1, tdim)
    with dolfinx.io.XDMFFile(comm, str(path), "w") as f:
        f.write_mesh(msh)
        for t in tags:
            f.write_meshtags(t)


def read_xdmf_mesh(comm, path, tag_names):
    """Read the mesh "mesh" and the MeshTags called ``tag_names`` (cells or facets) from XDMF."""
    import dolfinx.io

    with dolfinx.io.XDMFFile(comm, str(path), "r") as f:
        msh = f.read_mesh(name="mesh")
        tdim = msh.topology.dim
        msh.topology.create_entities(tdim - 1)
        msh.topology.create_connectivity(tdim - 1, tdim)
        tags = [f.read_meshtags(msh, name=n) for n in tag_names]
    return msh, tags


# --- particle-particle contact (compress.contact) -------------------------


def form_sparsity_pattern(a_form):
    """The (unassembled) DOLFINx sparsity pattern of bilinear form ``a_form``."""
    import dolfinx.fem

    return dolfinx.fem.create_sparsity_pattern(a_form)


def index_map_with_ghosts(comm, size_local: int, ghosts, owners):
    """An IndexMap with ``size_local`` owned indices and the given ghosts (global ids) and their owner ranks."""
    return dolfinx.cpp.common.IndexMap(
        comm, int(size_local), np.asarray(ghosts, dtype=np.int64), np.asarray(owners, dtype=np.int32)
    )


def block_sparsity_pattern(comm, index_map, bs: int):
    """An empty square sparsity pattern on ``index_map`` with block size ``bs`` (rows and columns)."""
    return dolfinx.cpp.la.SparsityPattern(comm, [index_map, index_map], [bs, bs])


def petsc_matrix_from_pattern(comm, pattern):
    """A preallocated PETSc matrix (blocked, local-to-global map set) from an assembled pattern."""
    import dolfinx.cpp.la.petsc  # noqa: F401

    return dolfinx.cpp.la.petsc.create_matrix(comm, pattern)


def scatter_reverse_add(function) -> None:
    """Sum the ghost entries of ``function``'s vector into their owners (ghosts keep their values)."""
    import dolfinx.la

    function.x.scatter_reverse(dolfinx.la.ScatterMode.add)


# --- rigid-wall contact on the facets near each wall (compress.problem) ------------


def facet_tags(msh, facets: np.ndarray, value: int = 1):
    """MeshTags of dimension tdim - 1 marking the local ``facets`` with ``value``."""
    facets = np.unique(np.asarray(facets, dtype=np.int32))
    return dolfinx.mesh.meshtags(msh, msh.topology.dim - 1, facets, np.full(len(facets), value, dtype=np.int32))


class FacetMovableForm:
    """A form compiled once whose exterior-facet integrals can be moved to another facet set.

    ``ufl_form`` must integrate over ``ds(subdomain_data=tags, subdomain_id=1)``; the JIT
    compilation (and UFL's signature computation, the expensive part) happens here once;
    :meth:`on_facets` builds the DOLFINx Form for a new facet set from the compiled code
    (DOLFINx 0.5: the ``Form_float64`` constructor as in ``dolfinx.fem.form``).
    """

    def __init__(self, ufl_form):
        import dolfinx.fem.forms as forms
        from dolfinx import jit
        from petsc4py import PETSc

        if PETSc.ScalarType != np.float64:
            raise NotImplementedError("FacetMovableForm needs real double precision PETSc")
        (domain,) = list(ufl_form.subdomain_data().keys())
        self.mesh = domain.ufl_cargo()
        self._ufcx, self._module, self._code = jit.ffcx_jit(
            self.mesh.comm, ufl_form, form_compiler_params={"scalar_type": "double"}, jit_params={}
        )
        self._V = [arg.ufl_function_space()._cpp_object for arg in ufl_form.arguments()]
        coefficients = ufl_form.coefficients()
        self._coeffs = [
            coefficients[self._ufcx.original_coefficient_position[i]]._cpp_object
            for i in range(self._ufcx.num_coefficients)
        ]
        self._constants = [c._cpp_object for c in ufl_form.constants()]
        self._cls = type("Form", (forms.FormMetaClass, dolfinx.cpp.fem.Form_float64), {})

    def on_facets(self, tags):
        """The DOLFINx Form integrating over the facets of MeshTags ``tags`` with value 1."""
        IT = dolfinx.cpp.fem.IntegralType
        subdomains = {IT.cell: None, IT.exterior_facet: tags, IT.interior_facet: None, IT.vertex: None}
        return self._cls(self._ufcx, self._V, self._coeffs, self._constants, subdomains, self.mesh,
                         self._module.ffi, self._code)


# =====================================================================================
# --- contact family (compress.contact): spaces, dofmaps, geometry --------------------
# =====================================================================================
# DOLFINx 0.5: ``dofmap.list`` and ``geometry.dofmap`` are AdjacencyLists (``.array`` flat);
# from 0.7 they are 2-D numpy arrays, and ``ufl_element().degree()`` becomes ``element.basix_element``.


def element_degree_and_block_size(V) -> tuple[int, int]:
    """(polynomial degree of ``V``'s element, dofmap block size): (1, 3) for a P1 vector space in 3-D."""
    return int(V.ufl_element().degree()), int(V.dofmap.index_map_bs)


def original_cell_index(msh) -> np.ndarray:
    """Input-order index of every local cell (owned, then ghosts) of a mesh created from arrays."""
    return np.asarray(msh.topology.original_cell_index)


def triangle_quadrature(degree: int) -> tuple[np.ndarray, np.ndarray]:
    """(points (nq, 2), weights (nq,)) of basix's default rule of ``degree`` on the reference triangle.

    basix 0.5/0.6: ``make_quadrature(QuadratureType, CellType, degree)``; from 0.7 the cell
    comes first and the rule is a keyword.
    """
    import basix

    return basix.make_quadrature(basix.QuadratureType.Default, basix.CellType.triangle, degree)
