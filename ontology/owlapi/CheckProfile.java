// OWL 2 DL profile check of Turtle ontology files as the OWL API (Protégé's library) sees them.
//
//   java -cp 'LIB/*' CheckProfile.java [--catalog catalog-v001.xml]... FILE...
//
// LIB holds the jars of ontology/owlapi/pom.xml; ontology/owl_profile.py fetches them and runs
// this.  Each FILE is opened with a manager of its own, as Protégé opens one file: its
// owl:imports are resolved only through the XML catalogs (the catalog-v001.xml beside the
// file, then the --catalog ones), never from the network.  Then the imports closure is
// checked against the OWL 2 DL profile and HermiT (for the OWL API) says whether it is
// consistent.  One tab-separated line per finding, for owl_profile.py to read:
//   FILE path | ONTOLOGY iri | IMPORT importer imported document | UNRESOLVED iri reason
//   | UNPARSED triple | VIOLATION text | CONSISTENT true/false | ERROR message | END
import java.io.File;
import java.net.URI;
import java.util.ArrayList;
import java.util.LinkedHashMap;
import java.util.LinkedHashSet;
import java.util.List;
import java.util.Map;
import java.util.Set;

import org.protege.xmlcatalog.CatalogUtilities;
import org.protege.xmlcatalog.XMLCatalog;
import org.semanticweb.HermiT.ReasonerFactory;
import org.semanticweb.owlapi.apibinding.OWLManager;
import org.semanticweb.owlapi.io.FileDocumentSource;
import org.semanticweb.owlapi.io.RDFParserMetaData;
import org.semanticweb.owlapi.io.RDFTriple;
import org.semanticweb.owlapi.model.IRI;
import org.semanticweb.owlapi.model.MissingImportHandlingStrategy;
import org.semanticweb.owlapi.model.OWLImportsDeclaration;
import org.semanticweb.owlapi.model.OWLOntology;
import org.semanticweb.owlapi.model.OWLOntologyIRIMapper;
import org.semanticweb.owlapi.model.OWLOntologyLoaderConfiguration;
import org.semanticweb.owlapi.model.OWLOntologyManager;
import org.semanticweb.owlapi.profiles.OWL2DLProfile;
import org.semanticweb.owlapi.profiles.OWLProfileViolation;
import org.semanticweb.owlapi.reasoner.OWLReasoner;

public class CheckProfile {
    static void out(String kind, Object... fields) {
        StringBuilder sb = new StringBuilder(kind);
        for (Object f : fields) {
            // one finding per line: escape what would split it
            sb.append('\t').append(String.valueOf(f).replace("\\", "\\\\").replace("\t", "\\t")
                    .replace("\r", "\\r").replace("\n", "\\n"));
        }
        System.out.println(sb);
    }

    public static void main(String[] args) throws Exception {
        List<File> catalogs = new ArrayList<>();
        List<File> files = new ArrayList<>();
        for (int i = 0; i < args.length; i++) {
            if (args[i].equals("--catalog")) catalogs.add(new File(args[++i]));
            else files.add(new File(args[i]));
        }
        for (File file : files) {
            out("FILE", file.getPath());
            try {
                check(file, catalogs);
            } catch (Throwable t) {
                out("ERROR", t.toString());
            }
            out("END");
        }
    }

    static void check(File file, List<File> extraCatalogs) throws Exception {
        // Protégé reads the catalog beside the file; the --catalog ones come after it
        Set<File> catalogs = new LinkedHashSet<>();
        File beside = new File(file.getAbsoluteFile().getParentFile(), "catalog-v001.xml");
        if (beside.isFile()) catalogs.add(beside.getCanonicalFile());
        for (File c : extraCatalogs) catalogs.add(c.getCanonicalFile());
        // read as Protégé reads them (its org.protege.xmlcatalog); the first that knows an IRI wins
        List<XMLCatalog> parsed = new ArrayList<>();
        for (File c : catalogs) parsed.add(CatalogUtilities.parseDocument(c.toURI().toURL()));

        OWLOntologyManager manager = OWLManager.createOWLOntologyManager();
        Map<String, String> unresolved = new LinkedHashMap<>();
        manager.getIRIMappers().clear();
        // Only the catalogs resolve imports.  An IRI they lack goes to a file that cannot
        // exist, so the OWL API reports it missing instead of fetching it from the web.
        manager.getIRIMappers().add((OWLOntologyIRIMapper) iri -> {
            for (XMLCatalog catalog : parsed) {
                URI doc = CatalogUtilities.getRedirect(iri.toURI(), catalog);
                if (doc == null) continue;
                if (!"file".equals(doc.getScheme()) || !new File(doc).isFile()) {
                    unresolved.put(iri.toString(), "the catalog maps it to " + doc + ", which is no local file");
                }
                return IRI.create(doc);
            }
            unresolved.put(iri.toString(), "not in the catalog (" + catalogs + ")");
            return IRI.create(new File(file.getAbsoluteFile().getParentFile(), "no-catalog-entry-for-an-import"));
        });
        manager.addMissingImportListener(e -> unresolved.putIfAbsent(
                e.getImportedOntologyURI().toString(), String.valueOf(e.getCreationException())));
        OWLOntologyLoaderConfiguration config = new OWLOntologyLoaderConfiguration()
                .setMissingImportHandlingStrategy(MissingImportHandlingStrategy.SILENT);
        OWLOntology ontology = manager.loadOntologyFromOntologyDocument(new FileDocumentSource(file), config);
        out("ONTOLOGY", ontology.getOntologyID().getOntologyIRI().isPresent()
                ? ontology.getOntologyID().getOntologyIRI().get() : "(anonymous)");

        for (OWLOntology o : ontology.getImportsClosure()) {
            for (OWLImportsDeclaration d : o.getImportsDeclarations()) {
                OWLOntology imported = manager.getImportedOntology(d);
                if (imported == null) {
                    unresolved.putIfAbsent(d.getIRI().toString(), "not loaded");
                } else if (!d.getIRI().equals(imported.getOntologyID().getOntologyIRI().orNull())
                        && !d.getIRI().equals(imported.getOntologyID().getVersionIRI().orNull())) {
                    // a wrong catalog entry loads some other file under the import's name
                    unresolved.put(d.getIRI().toString(), "resolved to " + manager.getOntologyDocumentIRI(imported)
                            + ", whose ontology is " + imported.getOntologyID());
                } else {
                    out("IMPORT", o.getOntologyID().getOntologyIRI().orNull(), d.getIRI(),
                            manager.getOntologyDocumentIRI(imported));
                }
            }
            var meta = manager.getOntologyFormat(o).getOntologyLoaderMetaData();
            if (meta instanceof RDFParserMetaData) {
                // triples the OWL API could not turn into axioms: Protégé would drop them
                for (RDFTriple t : ((RDFParserMetaData) meta).getUnparsedTriples()) {
                    out("UNPARSED", manager.getOntologyDocumentIRI(o) + ": " + t);
                }
            }
        }
        for (Map.Entry<String, String> e : unresolved.entrySet()) out("UNRESOLVED", e.getKey(), e.getValue());

        for (OWLProfileViolation v : new OWL2DLProfile().checkOntology(ontology).getViolations()) {
            out("VIOLATION", v.toString());
        }

        OWLReasoner reasoner = new ReasonerFactory().createReasoner(ontology);
        try {
            out("CONSISTENT", reasoner.isConsistent());
        } finally {
            reasoner.dispose();
        }
    }
}
