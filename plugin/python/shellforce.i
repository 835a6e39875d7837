// Python bindings of OmmCoreShell::ShellForce: a class that is an openmm.Force.
%module shellforce

%import(module="openmm") "swig/OpenMMSwigHeaders.i"

%{
// What OpenMM's typemaps.i expects from its including module: numpy's C API, loaded on first use.
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>
static bool isNumpyAvailable() {
    static int available = -1;
    if (available < 0) {
        available = _import_array() < 0 ? 0 : 1;
        if (!available)
            PyErr_Clear();
    }
    return available == 1;
}
%}
%include "swig/typemaps.i"
%include "std_string.i"

%{
#include "ShellForce.h"
#include "ShellIntegrator.h"
#include "OpenMM.h"
#include "OpenMMAmoeba.h"
#include "OpenMMDrude.h"
#include "openmm/RPMDIntegrator.h"
#include "openmm/RPMDMonteCarloBarostat.h"
#include "openmm/serialization/XmlSerializer.h"
#include <sstream>

#ifndef SHELLFORCE_OPENMM_VERSION
#define SHELLFORCE_OPENMM_VERSION "unknown"
#endif

// Raise a C++ exception as openmm.OpenMMException where that class exists, else as Exception.
static void shellforce_raise(const char* what) {
    PyObject* type = PyExc_Exception;
    PyObject* module = PyImport_ImportModule("openmm");
    PyObject* cls = module ? PyObject_GetAttrString(module, "OpenMMException") : NULL;
    PyErr_Clear();
    if (cls && PyType_Check(cls))
        type = cls;
    PyErr_SetString(type, what);
    Py_XDECREF(cls);
    Py_XDECREF(module);
}

// A Python sequence of integers (numpy arrays included) as std::vector<int>; returns 0 on failure.
static int shellforce_to_vector_int(PyObject* obj, std::vector<int>& out) {
    PyObject* seq = PySequence_Fast(obj, "expected a sequence of integers");
    if (!seq)
        return 0;
    Py_ssize_t n = PySequence_Fast_GET_SIZE(seq);
    out.resize(n);
    PyObject** items = PySequence_Fast_ITEMS(seq);
    for (Py_ssize_t i = 0; i < n; i++) {
        long v = PyLong_AsLong(items[i]);
        if (v == -1 && PyErr_Occurred()) {
            Py_DECREF(seq);
            return 0;
        }
        out[i] = (int) v;
    }
    Py_DECREF(seq);
    return 1;
}
%}

%exception {
    try {
        $action
    } catch (std::exception& e) {
        shellforce_raise(e.what());
        SWIG_fail;
    }
}

%typemap(in) const std::vector<int>& (std::vector<int> v) {
    if (!shellforce_to_vector_int($input, v))
        SWIG_fail;
    $1 = &v;
}
%typemap(typecheck, precedence=SWIG_TYPECHECK_INT32_ARRAY) const std::vector<int>& {
    $1 = PySequence_Check($input) ? 1 : 0;
}
%typemap(out) const std::vector<int>& {
    $result = PyList_New($1->size());
    for (size_t i = 0; i < $1->size(); i++)
        PyList_SET_ITEM($result, i, PyLong_FromLong((*$1)[i]));
}
%typemap(out) std::vector<int> {
    $result = PyList_New($1.size());
    for (size_t i = 0; i < $1.size(); i++)
        PyList_SET_ITEM($result, i, PyLong_FromLong($1[i]));
}
%typemap(out) std::vector<double> {
    $result = PyList_New($1.size());
    for (size_t i = 0; i < $1.size(); i++)
        PyList_SET_ITEM($result, i, PyFloat_FromDouble($1[i]));
}
%typemap(out) const std::vector<double>& {
    $result = PyList_New($1->size());
    for (size_t i = 0; i < $1->size(); i++)
        PyList_SET_ITEM($result, i, PyFloat_FromDouble((*$1)[i]));
}

%inline %{
/** The OpenMM version this module was compiled against. */
const char* built_against_openmm() { return SHELLFORCE_OPENMM_VERSION; }
%}

namespace OmmCoreShell {

%copyctor ShellForce;

class ShellForce : public OpenMM::Force {
public:
    ShellForce(const std::string& kind, const std::string& plasticity = "none");
    const std::string& getKind() const;
    const std::string& getPlasticity() const;
    int getParticlesPerTerm() const;
    int getNumTerms() const;
    int addTerm(const std::vector<int>& particles, double restValue = 0.0);
    void addTerms(const std::vector<int>& particles, const std::vector<double>& restValues);
    std::vector<int> getTermParticles(int index) const;
    double getRestValue(int index) const;
    void setRestValue(int index, double value);
    const std::vector<int>& getParticles() const;
    const std::vector<double>& getRestValues() const;
    void setRestValues(const std::vector<double>& values);
    void addExclusions(const std::vector<int>& pairs);
    const std::vector<int>& getExclusions() const;
    int getNumExclusions() const;
    double getSkin() const;
    void setSkin(double value);
    int getNumGlobalParameters() const;
    const std::string& getGlobalParameterName(int index) const;
    double getGlobalParameterDefaultValue(int index) const;
    void setGlobalParameterDefaultValue(int index, double value);
    void setParameterDefault(const std::string& name, double value);
    int getNumThreads() const;
    void setNumThreads(int n);
    int getParallelThreshold() const;
    void setParallelThreshold(int n);
    void updateParametersInContext(OpenMM::Context& context);
    bool usesPeriodicBoundaryConditions() const;

    %extend {
        /** The ShellForce a System's Force is (system.getForce returns an openmm.Force). */
        static OmmCoreShell::ShellForce& cast(OpenMM::Force& force) {
            OmmCoreShell::ShellForce* f = dynamic_cast<OmmCoreShell::ShellForce*>(&force);
            if (f == NULL)
                throw OpenMM::OpenMMException("cast: the Force is not a ShellForce");
            return *f;
        }
        /** Whether a Force is a ShellForce. */
        static bool isinstance(OpenMM::Force& force) {
            return dynamic_cast<OmmCoreShell::ShellForce*>(&force) != NULL;
        }
        /** A new ShellForce from its XML (XmlSerializer.serialize of one). */
        %newobject _fromXml;
        static OmmCoreShell::ShellForce* _fromXml(const std::string& xml) {
            std::istringstream in(xml);
            OpenMM::Force* force = OpenMM::XmlSerializer::deserialize<OpenMM::Force>(in);
            OmmCoreShell::ShellForce* f = dynamic_cast<OmmCoreShell::ShellForce*>(force);
            if (f == NULL) {
                delete force;
                throw OpenMM::OpenMMException("the XML is not a ShellForce's");
            }
            return f;
        }
    }

    %pythoncode %{
    # openmm.Force copies through XmlSerializer.clone, which returns a plain Force for a plugin's
    # class: copy with the C++ copy constructor instead, and unpickle through _fromXml.
    def __copy__(self):
        import copy as _copy
        duplicate = ShellForce(self)
        attributes = {key: value for key, value in self.__dict__.items() if key != "this"}
        duplicate.__dict__.update(_copy.deepcopy(attributes))
        return duplicate

    def __deepcopy__(self, memo):
        return self.__copy__()

    def __getstate__(self):
        import openmm as _mm
        return _mm.XmlSerializer.serialize(self)

    def __setstate__(self, state):
        force = ShellForce._fromXml(state)
        self.this = force.this

    def __repr__(self):
        return f"<ShellForce {self.getKind()!r} name={self.getName()!r} terms={self.getNumTerms()}>"
    %}
};


class ShellIntegrator : public OpenMM::Integrator {
public:
    ShellIntegrator(double temperature, double frictionCoeff, double stepSize);
    double getTemperature() const;
    void setTemperature(double temp);
    double getFriction() const;
    void setFriction(double coeff);
    int getRandomNumberSeed() const;
    void setRandomNumberSeed(int seed);
    int getParallelThreshold() const;
    void setParallelThreshold(int n);
    double getCoreFriction() const;
    void setCoreFriction(double mu);
    double getWallFriction() const;
    void setWallFriction(double mu);
    double getFrictionWork() const;
    double getCoreFrictionForceZ() const;
    void step(int steps);

    %extend {
        /** The standard normals that particles [first, first + count) draw at a step, 3 each, flat. */
        static std::vector<double> sampleNormals(int seed, long long step, int first, int count) {
            std::vector<double> out(3 * (size_t) count);
            const uint64_t key = OmmCoreShell::ShellIntegrator::keyOf(seed);
            for (int i = 0; i < count; i++)
                OmmCoreShell::ShellIntegrator::normals(key, step, first + i, &out[3 * (size_t) i]);
            return out;
        }
    }

    %pythoncode %{
    def __repr__(self):
        return (f"<ShellIntegrator T={self.getTemperature()!r} K friction={self.getFriction()!r} "
                f"dt={self.getStepSize()!r} seed={self.getRandomNumberSeed()}>")
    %}
};

}
